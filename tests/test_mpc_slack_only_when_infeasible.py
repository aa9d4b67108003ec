"""The lateral-deviation slack of the MPC engages exactly when the hard problem is infeasible."""

from __future__ import annotations

import numpy as np
import pytest

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_cvxpy import solve_with_cvxpy
from fdwev_control.mpc_model import LATERAL_DEVIATION
from fdwev_control.mpc_qp import CondensedQpBuilder, OsqpCondensedSolver

BICYCLE = LinearBicycle.from_vehicle(load_vehicle_params())


def qp_for(offset_m: float, heading_rad: float, config: MpcConfig):
    return CondensedQpBuilder(BICYCLE, config).build(
        np.array([offset_m, 0.0, heading_rad, 0.0]), 0.0, 10.0, 8.0, np.zeros(config.prediction_horizon)
    )


# Paper signs: dy is the path's offset seen from the vehicle; the bound is |dy| <= 0.5 m.
@pytest.mark.parametrize(
    ("offset_m", "heading_rad"),
    [(0.3, 0.0), (0.45, 0.03), (0.49, 0.0), (0.52, 0.0), (0.7, 0.0), (0.35, 0.06), (-0.6, -0.02)],
)
def test_slack_positive_iff_hard_problem_infeasible(offset_m, heading_rad):
    config = MpcConfig()
    qp = qp_for(offset_m, heading_rad, config)
    hard_reference = solve_with_cvxpy(qp, allow_slack=False)
    hard_feasible = hard_reference.status == "optimal"
    assert hard_reference.status in ("optimal", "infeasible")
    solution = OsqpCondensedSolver(config).solve(qp)
    assert solution.accepted, solution.status
    assert solution.hard_infeasible == (not hard_feasible)
    names = qp.active_constraints(solution.input_changes, solution.slack)
    peak = np.max(np.abs(qp.predicted_outputs(solution.input_changes)[:, LATERAL_DEVIATION]))
    if hard_feasible:
        assert solution.slack == 0.0
        assert "lateral_deviation_slack" not in names
        assert peak <= config.max_lateral_deviation_m + 2e-5
        assert solution.objective == pytest.approx(hard_reference.objective, rel=1e-5)
    else:
        assert solution.slack > 1e-4
        assert "lateral_deviation_slack" in names
        # The soft optimum is the cvxpy optimum of the same soft problem, and the bound it holds
        # is exactly 0.5 m + eps.
        soft_reference = solve_with_cvxpy(qp, allow_slack=True)
        assert solution.slack == pytest.approx(soft_reference.slack, rel=1e-3, abs=1e-5)
        assert solution.objective == pytest.approx(soft_reference.objective, rel=1e-5)
        assert peak <= config.max_lateral_deviation_m + solution.slack + 2e-5


def test_current_offset_beyond_bound_needs_slack_of_at_least_the_excess():
    config = MpcConfig()
    qp = qp_for(0.7, 0.0, config)
    solution = OsqpCondensedSolver(config).solve(qp)
    # dy(k+1) cannot move much in one step: the violation at the first step bounds eps below.
    first = qp.predicted_outputs(solution.input_changes)[0, LATERAL_DEVIATION]
    assert solution.slack >= first - config.max_lateral_deviation_m - 2e-5
    assert solution.slack > 0.15
