"""The OSQP solution of the MPC's QP: equals the closed form when nothing binds, holds every
constraint when something binds (a case per constraint), and is the optimum (cvxpy/Clarabel)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_cvxpy import solve_with_cvxpy
from fdwev_control.mpc_model import FRONT_SLIP_ANGLE, LATERAL_DEVIATION, YAW_RATE
from fdwev_control.mpc_qp import CondensedQpBuilder, OsqpCondensedSolver, unconstrained_input_changes

BICYCLE = LinearBicycle.from_vehicle(load_vehicle_params())
#: Relaxed limits, so that each case binds only the constraint it is built for.
LOOSE = {
    "max_front_wheel_angle_rad": math.radians(25.0),
    "max_front_wheel_angle_change_rad": math.radians(25.0),
    "max_lateral_deviation_m": 10.0,
    "lateral_acceleration_factor": 1.0,
    "road_adhesion_mu": 1.5,
    "max_front_slip_angle_rad": math.radians(15.0),
}


def build(config, state, previous=0.0, vx=10.0, preview=8.0, demand=0.0):
    return CondensedQpBuilder(BICYCLE, config).build(
        np.asarray(state, dtype=float), previous, vx, preview, np.full(config.prediction_horizon, demand)
    )


def assert_all_constraints_hold(config, qp, du, vx):
    """Check the returned sequence against the limits themselves (not the QP rows)."""
    tol = 2.0e-5
    steer = qp.steering_sequence(du)
    z = qp.predicted_outputs(du)
    assert np.all(np.abs(steer) <= config.max_front_wheel_angle_rad + tol)
    assert np.all(np.abs(du) <= config.max_front_wheel_angle_change_rad + tol)
    assert np.all(np.abs(z[:, LATERAL_DEVIATION]) <= config.max_lateral_deviation_m + tol)
    assert np.all(np.abs(z[:, YAW_RATE]) <= config.yaw_rate_limit_radps(vx) + tol)
    assert np.all(np.abs(z[:, FRONT_SLIP_ANGLE]) <= config.max_front_slip_angle_rad + tol)


def test_unconstrained_solution_equals_closed_form():
    config = MpcConfig()
    qp = build(config, [0.02, 0.0, 0.002, 0.0], previous=0.001)
    closed = unconstrained_input_changes(qp.hessian_n, qp.gradient_m)
    assert qp.active_constraints(closed) == ()  # the closed form is feasible here: nothing binds
    solution = OsqpCondensedSolver(config).solve(qp)
    assert solution.status == "solved"
    np.testing.assert_allclose(solution.input_changes, closed, atol=1e-7)
    assert solution.objective == pytest.approx(qp.objective(closed), rel=1e-6)


def test_closed_form_is_half_n_inverse_m():
    config = MpcConfig()
    qp = build(config, [0.2, 0.1, -0.02, 0.05], previous=0.01, demand=0.2)
    closed = unconstrained_input_changes(qp.hessian_n, qp.gradient_m)
    # Stationarity of V = C - dU^T M + dU^T N dU:  -M + 2 N dU = 0.
    np.testing.assert_allclose(2.0 * qp.hessian_n @ closed, qp.gradient_m, rtol=1e-9)


CASES = {
    # Path 0.4 m to the left on a straight: the wheel angle wants to move faster than allowed.
    "front_wheel_angle_rate": (
        {**LOOSE, "max_front_wheel_angle_change_rad": math.radians(0.47)},
        dict(state=[0.4, 0.0, 0.0, 0.0]),
    ),
    # Tight bend at low speed, already near the bound: the angle saturates.
    "front_wheel_angle": (
        {**LOOSE, "max_front_wheel_angle_rad": math.radians(20.0)},
        dict(state=[0.3, 0.0, 0.1, 0.0], previous=math.radians(19.5), vx=3.0, preview=4.0, demand=0.9),
    ),
    # Low adhesion: the bend asks for more yaw rate than 0.85 mu g / V_x.
    "yaw_rate": (
        {**LOOSE, "road_adhesion_mu": 0.2},
        dict(state=[0.0, 0.0, 0.0, 0.0], demand=0.25),
    ),
    # A large correction with a tight slip-angle bound.
    "front_slip_angle": (
        {**LOOSE, "max_front_slip_angle_rad": math.radians(0.3)},
        dict(state=[0.4, 0.0, 0.0, 0.0]),
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_constraint_binds_and_all_hold(name):
    fields, case = CASES[name]
    config = MpcConfig(**fields)
    qp = build(config, **case)
    closed = unconstrained_input_changes(qp.hessian_n, qp.gradient_m)
    solution = OsqpCondensedSolver(config).solve(qp)
    assert solution.accepted, solution.status
    assert not solution.hard_infeasible
    active = qp.active_constraints(solution.input_changes)
    assert name in active, active
    assert_all_constraints_hold(config, qp, solution.input_changes, case.get("vx", 10.0))
    # It is the optimum, not merely feasible: an interior-point solve of the same QP agrees.
    reference = solve_with_cvxpy(qp, allow_slack=False)
    assert reference.status == "optimal"
    assert solution.objective == pytest.approx(reference.objective, rel=1e-5, abs=1e-6)
    np.testing.assert_allclose(solution.input_changes, reference.input_changes, atol=5e-5)
    # And the unconstrained optimum breaks the limits, so the constraint really shaped it.
    values = qp.constraint_matrix @ np.append(closed, 0.0)
    assert np.any((values < qp.lower - 1e-6) | (values > qp.upper + 1e-6))
    assert np.max(np.abs(closed - solution.input_changes)) > 1e-4


def test_lateral_deviation_bound_binds_without_slack_when_feasible():
    """Heading away from the path: the soft |dy| bound binds; the hard problem is feasible, so
    the slack stays 0."""
    loose = MpcConfig(**LOOSE)
    state = [-0.2, 0.0, -0.06, 0.0]  # drifting towards negative dy at 0.6 m/s
    free_peak = np.max(np.abs(build(loose, state).predicted_outputs(
        OsqpCondensedSolver(loose).solve(build(loose, state)).input_changes)[:, LATERAL_DEVIATION]))
    bound = free_peak - 0.03
    config = dataclasses.replace(loose, max_lateral_deviation_m=bound)
    qp = build(config, state)
    solution = OsqpCondensedSolver(config).solve(qp)
    assert solution.status == "solved" and not solution.hard_infeasible
    assert solution.slack == 0.0
    names = qp.active_constraints(solution.input_changes, solution.slack)
    assert "lateral_deviation" in names and "lateral_deviation_slack" not in names
    assert_all_constraints_hold(config, qp, solution.input_changes, 10.0)
    reference = solve_with_cvxpy(qp, allow_slack=False)
    assert solution.objective == pytest.approx(reference.objective, rel=1e-5)
