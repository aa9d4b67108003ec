"""The MPC's QP written in cvxpy, for comparison only (``scripts/bench_mpc`` and the tests).

:func:`solve_with_cvxpy` rebuilds the very :class:`~fdwev_control.mpc_qp.CondensedQp` the OSQP
path solves as a cvxpy problem on every call, the way many Python MPC examples do, and solves it
with an interior-point solver (Clarabel by default) to high accuracy. The controller never
imports this module (cvxpy is slow to import and to canonicalise).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from fdwev_control.mpc_qp import CondensedQp


@dataclass(frozen=True)
class CvxpySolution:
    status: str
    input_changes: np.ndarray
    slack: float
    objective: float


def solve_with_cvxpy(qp: CondensedQp, allow_slack: bool = True, solver: str = "CLARABEL") -> CvxpySolution:
    """Build and solve ``min dU^T N dU - M^T dU + rho eps^2`` s.t. ``lower <= A [dU; eps] <= upper``
    (eps pinned to 0 when ``allow_slack`` is False)."""
    n_c = qp.num_moves
    du = cp.Variable(n_c)
    eps = cp.Variable()
    # N is symmetric positive definite by construction; psd_wrap skips cvxpy's eigenvalue check.
    objective = (cp.quad_form(du, cp.psd_wrap(qp.hessian_n)) - qp.gradient_m @ du
                 + qp.slack_weight * cp.square(eps))
    values = qp.constraint_matrix[:, :n_c] @ du + qp.constraint_matrix[:, n_c] * eps
    finite_lo = np.isfinite(qp.lower)
    finite_hi = np.isfinite(qp.upper)
    constraints = [
        values[np.flatnonzero(finite_lo)] >= qp.lower[finite_lo],
        values[np.flatnonzero(finite_hi)] <= qp.upper[finite_hi],
    ]
    if not allow_slack:
        constraints.append(eps == 0.0)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    problem.solve(solver=solver)
    if du.value is None:
        return CvxpySolution(str(problem.status), np.full(n_c, np.nan), float("nan"), float("nan"))
    solution = np.asarray(du.value, dtype=float)
    slack = max(float(eps.value), 0.0)
    return CvxpySolution(str(problem.status), solution, slack, qp.objective(solution, slack))
