"""The MPC's condensed QP (paper, section 4.2) and its OSQP solver.

Decision vector ``z = [dU (Nc), eps]``: the front-wheel-angle changes and one slack of the soft
lateral-deviation bound. Objective, as the paper writes it,
``V = ||Z - R||_Q^2 + ||U||_Ru^2 + ||dU||_R^2 + rho eps^2 = C - dU^T M + dU^T N dU + rho eps^2``
with ``N = S^T Q S + R + Lambda^T R_u Lambda`` and ``M = 2 S^T Q e - 2 Lambda^T R_u Gamma u(k-1)``,
where ``e = R - free`` (the paper's ``R - Hx - Pu(k-1)``, here also minus the previewed demand's
response). Constraints, in row order (:data:`CONSTRAINT_GROUPS`):

* ``front_wheel_angle``: ``|u(k+j)| <= delta_max``, j < Nc;
* ``front_wheel_angle_rate``: ``|dU_j| <= d_delta_max``;
* ``lateral_deviation_upper/lower``: ``-dy_max - eps <= dy(k+i) <= dy_max + eps``, i = 1..Np;
* ``lateral_deviation_slack``: ``eps >= 0`` (pinned to 0 for the hard problem);
* ``yaw_rate``: ``|phi_dot(k+i)| <= factor mu g / V_x``;
* ``front_slip_angle``: ``|alpha_f(k+i)| <= alpha_max``.

Free rear steering (``rear_steering = "free"``): ``z = [dU_f (Nc), dU_r (Nc), eps]``, the
weighted outputs add the body side-slip (reference 0), R gets the rear moves' own weight, and
three groups join (:data:`FREE_REAR_GROUPS`): ``rear_wheel_angle`` and ``rear_wheel_angle_rate``
after the front ones, ``rear_slip_angle`` (``|alpha_r(k+i)| <= alpha_r,max``) last.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse
from numba import njit

from fdwev_common.lateral_model import LinearBicycle
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_model import (
    FREE_REAR_WEIGHTED_OUTPUTS,
    FRONT_SLIP_ANGLE,
    LATERAL_DEVIATION,
    NUM_WEIGHTED_OUTPUTS,
    REAR_SLIP_ANGLE,
    YAW_RATE,
    DiscreteErrorModel,
    Predictor,
    blas_order_transposed_matmul,
    build_free_rear_error_model,
    doubling_count,
    fill_front_free_response,
    fill_front_input_response,
    fill_front_model_inputs,
    model_speed_mps,
    reference_outputs,
)

#: Constraint groups of the QP, in row order.
CONSTRAINT_GROUPS = (
    "front_wheel_angle",
    "front_wheel_angle_rate",
    "lateral_deviation_upper",
    "lateral_deviation_lower",
    "lateral_deviation_slack",
    "yaw_rate",
    "front_slip_angle",
)
#: The constraint groups with free rear steering, in row order.
FREE_REAR_GROUPS = (
    "front_wheel_angle",
    "front_wheel_angle_rate",
    "rear_wheel_angle",
    "rear_wheel_angle_rate",
    "lateral_deviation_upper",
    "lateral_deviation_lower",
    "lateral_deviation_slack",
    "yaw_rate",
    "front_slip_angle",
    "rear_slip_angle",
)

#: The groups that bound a predicted output over i = 1..Np: the output (:data:`OUTPUT_NAMES`
#: index) and whether the lower and the upper side is bounded, ``-b - free <= S dU <= b - free``
#: (plus the slack column for the lateral deviation).
OUTPUT_ROW_GROUPS: dict[str, tuple[int, bool, bool]] = {
    "lateral_deviation_upper": (LATERAL_DEVIATION, False, True),
    "lateral_deviation_lower": (LATERAL_DEVIATION, True, False),
    "yaw_rate": (YAW_RATE, True, True),
    "front_slip_angle": (FRONT_SLIP_ANGLE, True, True),
}
#: With free rear steering the rear slip angle is bounded too.
FREE_REAR_OUTPUT_ROW_GROUPS = {**OUTPUT_ROW_GROUPS, "rear_slip_angle": (REAR_SLIP_ANGLE, True, True)}

#: OSQP statuses whose solution is used; anything else falls back to the shifted plan.
ACCEPTED_STATUSES = ("solved", "solved inaccurate")
#: OSQP statuses that mean the hard problem has no solution (then the slack is freed).
INFEASIBLE_STATUSES = ("primal infeasible", "primal infeasible inaccurate")

#: OSQP settings that are not tunables, chosen by measurement on closed-loop ticks
#: (``scripts/bench_mpc`` prints the time and the iterations per tick): one Ruiz equilibration
#: pass instead of ten (with more passes, ticks where several nearly parallel |dy| rows bind
#: needed far more iterations); polishing, which makes the solution exact once ADMM has found the
#: active set, so moderate tolerances suffice; termination checked every 5 iterations (default
#: 25), since a warm-started tick needs only a few dozen.
OSQP_FIXED_SETTINGS: dict[str, object] = {
    "verbose": False, "polishing": True, "warm_starting": True, "check_termination": 5, "scaling": 1,
}

#: In the soft problem OSQP sees the slack as eps / SLACK_VARIABLE_SCALE: its cost curvature rho
#: is six decades below that of dU, and this rescaling cuts the iterations of soft-problem
#: ticks. (The hard problem keeps the scale 1: there it slowed ticks with binding |dy| rows.)
SLACK_VARIABLE_SCALE = 100.0

#: OSQP's infinity: bounds beyond it are clipped to it before they reach OSQP (as its wrapper does).
_OSQP_INFTY = float(osqp.constant("OSQP_INFTY"))

#: A constraint row counts as active within this fraction of its group's bound.
ACTIVE_RELATIVE_TOLERANCE = 1.0e-4


@dataclass
class CondensedQp:
    """One tick's QP: minimise ``dU^T N dU - dU^T M + constant + rho eps^2`` subject to
    ``lower <= A [dU; eps] <= upper``. Its arrays are not to be written to: QPs of consecutive
    ticks at the same V_x and L_eff share S, N and A (:meth:`CondensedQpBuilder.build`)."""

    hessian_n: np.ndarray
    gradient_m: np.ndarray
    #: The objective's dU-free part (so :meth:`objective` is the paper's V(k)).
    constant: float
    slack_weight: float
    constraint_matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    #: Row slice of each constraint group.
    groups: dict[str, slice]
    #: Magnitude of each row's bound (for the active-constraint test).
    bound_scale: np.ndarray
    previous_steer_rad: float
    free_outputs: np.ndarray
    response: np.ndarray
    reference: np.ndarray
    #: Free rear steering: u_r(k-1); the rear moves follow the front ones in dU.
    previous_rear_rad: float = 0.0
    free_rear: bool = False
    #: The moves' rate bounds in dU order (the rate rows' upper bounds; None: read from them).
    move_rate_bounds: np.ndarray | None = None
    #: The first row of each group, in ``groups`` order (None: read from ``groups``).
    group_starts: np.ndarray | None = None

    @property
    def num_moves(self) -> int:
        return self.hessian_n.shape[0]

    @property
    def control_horizon(self) -> int:
        return self.num_moves // 2 if self.free_rear else self.num_moves

    def objective(self, input_changes: np.ndarray, slack: float = 0.0) -> float:
        """V(k) at (dU, eps), including the constant part."""
        du = np.asarray(input_changes, dtype=float)
        return float(
            du @ self.hessian_n @ du - du @ self.gradient_m + self.constant + self.slack_weight * slack**2
        )

    def lateral_deviation_bound_unreachable(self) -> bool:
        """A sufficient test that the hard problem is infeasible: some predicted |dy(k+i)| stays
        beyond the bound even if every move went at its rate bound in the helpful direction
        (typically: the car is already more than the bound off the path)."""
        rates = self.move_rate_bounds
        if rates is None:
            rate_groups = ("front_wheel_angle_rate", "rear_wheel_angle_rate")
            rates = np.concatenate([self.upper[self.groups[g]] for g in rate_groups if g in self.groups])
        return _bound_unreachable(
            self.constraint_matrix, self.upper, self.free_outputs,
            self.groups["lateral_deviation_upper"].start, np.asarray(rates, dtype=float),
        )

    def steering_sequence(self, input_changes: np.ndarray) -> np.ndarray:
        """Absolute front wheel angles u(k..k+Nc-1) of a dU sequence."""
        if self.free_rear:
            return self.previous_steer_rad + np.cumsum(input_changes[: self.control_horizon])
        return self.previous_steer_rad + np.cumsum(input_changes)

    def steering_plan(self, input_changes: np.ndarray) -> np.ndarray:
        """u(k-1), then :meth:`steering_sequence` (the plan's knots)."""
        plan = np.empty(self.control_horizon + 1)
        _fill_plan_knots(self.previous_steer_rad, input_changes, plan)
        return plan

    def rear_sequence(self, input_changes: np.ndarray) -> np.ndarray:
        """Free rear steering: absolute rear wheel angles u_r(k..k+Nc-1) of a dU sequence."""
        return self.previous_rear_rad + np.cumsum(input_changes[self.control_horizon:])

    def predicted_outputs(self, input_changes: np.ndarray) -> np.ndarray:
        """z(k+1..k+Np), shape (Np, 5), of a dU sequence."""
        return self.free_outputs + self.response @ np.asarray(input_changes, dtype=float)

    def active_constraints(self, input_changes: np.ndarray, slack: float = 0.0) -> tuple[str, ...]:
        """Groups with a row at its bound (within :data:`ACTIVE_RELATIVE_TOLERANCE` of the
        bound's size); the two lateral-deviation sides report as ``lateral_deviation``, and
        ``lateral_deviation_slack`` means eps > 0."""
        starts = self.group_starts
        if starts is None:
            starts = np.array([rows.start for rows in self.groups.values()], dtype=np.int64)
        group_at_bound = np.empty(starts.size, dtype=np.bool_)
        _groups_at_bound(
            self.constraint_matrix, np.asarray(input_changes, dtype=float), float(slack), self.lower,
            self.upper, self.bound_scale, ACTIVE_RELATIVE_TOLERANCE, starts, group_at_bound,
        )
        names: list[str] = []
        for name, hit in zip(self.groups, group_at_bound.tolist(), strict=True):
            if hit and name != "lateral_deviation_slack":
                base = "lateral_deviation" if name.startswith("lateral_deviation") else name
                if base not in names:
                    names.append(base)
        if slack > ACTIVE_RELATIVE_TOLERANCE * self.bound_scale[self.groups["lateral_deviation_slack"].start]:
            names.append("lateral_deviation_slack")
        return tuple(names)


@njit(cache=True)
def _fill_plan_knots(previous_rad: float, input_changes: np.ndarray, plan: np.ndarray) -> None:
    """``plan = [u(k-1), u(k-1) + cumsum(dU)]`` over the plan's length (the running sum in
    numpy's order)."""
    plan[0] = previous_rad
    total = input_changes[0]
    plan[1] = previous_rad + total
    for j in range(1, plan.size - 1):
        total = total + input_changes[j]
        plan[j + 1] = previous_rad + total


@njit(cache=True)
def _bound_unreachable(
    constraint_matrix: np.ndarray, upper: np.ndarray, free: np.ndarray, first_row: int, rates: np.ndarray
) -> bool:
    """:meth:`CondensedQp.lateral_deviation_bound_unreachable`: with the |dy| rows' reach
    ``sum_j |S_dy[i, j]| rate_j`` and dy_max = upper + free dy of the upper rows, whether some
    ``|free dy(k+i)| - reach > dy_max``."""
    for i in range(free.shape[0]):
        row = first_row + i
        reach = 0.0
        for j in range(rates.size):
            reach += abs(constraint_matrix[row, j]) * rates[j]
        dy = free[i, LATERAL_DEVIATION]
        if abs(dy) - reach > upper[row] + dy:
            return True
    return False


@njit(cache=True)
def _groups_at_bound(
    constraint_matrix: np.ndarray,
    input_changes: np.ndarray,
    slack: float,
    lower: np.ndarray,
    upper: np.ndarray,
    bound_scale: np.ndarray,
    relative_tolerance: float,
    starts: np.ndarray,
    hit: np.ndarray,
) -> None:
    """Per constraint group (rows from ``starts[g]`` to the next start), whether a row of
    ``A [dU; eps]`` lies within ``relative_tolerance * bound_scale`` of its lower or upper bound."""
    rows = constraint_matrix.shape[0]
    for group in range(starts.size):
        stop = starts[group + 1] if group + 1 < starts.size else rows
        hit[group] = False
        for row in range(starts[group], stop):
            value = 0.0
            for j in range(input_changes.size):
                value += constraint_matrix[row, j] * input_changes[j]
            value += constraint_matrix[row, input_changes.size] * slack
            tolerance = relative_tolerance * bound_scale[row]
            if value - lower[row] <= tolerance or upper[row] - value <= tolerance:
                hit[group] = True
                break


def constraint_layout(
    prediction_horizon: int, control_horizon: int, free_rear: bool = False
) -> dict[str, slice]:
    """Row slices of the constraint groups (fixed for given horizons)."""
    sizes = {
        "front_wheel_angle": control_horizon,
        "front_wheel_angle_rate": control_horizon,
        "rear_wheel_angle": control_horizon,
        "rear_wheel_angle_rate": control_horizon,
        "lateral_deviation_upper": prediction_horizon,
        "lateral_deviation_lower": prediction_horizon,
        "lateral_deviation_slack": 1,
        "yaw_rate": prediction_horizon,
        "front_slip_angle": prediction_horizon,
        "rear_slip_angle": prediction_horizon,
    }
    groups, row = {}, 0
    for name in FREE_REAR_GROUPS if free_rear else CONSTRAINT_GROUPS:
        groups[name] = slice(row, row + sizes[name])
        row += sizes[name]
    return groups


def constraint_sparsity(
    prediction_horizon: int, control_horizon: int, free_rear: bool = False
) -> np.ndarray:
    """Structural non-zeros of the constraint matrix (rows x (moves + 1)), independent of values."""
    n_p, n_c = prediction_horizon, control_horizon
    groups = constraint_layout(n_p, n_c, free_rear)
    n_moves = 2 * n_c if free_rear else n_c
    mask = np.zeros((max(g.stop for g in groups.values()), n_moves + 1), dtype=bool)
    causal = np.arange(n_p)[:, None] >= np.arange(n_c)[None, :]  # z(k+i) depends on dU_j, j <= i-1
    axes = [("front", slice(0, n_c))]
    if free_rear:
        axes.append(("rear", slice(n_c, n_moves)))
    for axle, moves in axes:
        mask[groups[f"{axle}_wheel_angle"], moves] = np.tril(np.ones((n_c, n_c), dtype=bool))
        mask[groups[f"{axle}_wheel_angle_rate"], moves] = np.eye(n_c, dtype=bool)
        for name in ("lateral_deviation_upper", "lateral_deviation_lower", "yaw_rate", "front_slip_angle",
                     "rear_slip_angle"):
            if name in groups:
                mask[groups[name], moves] = causal
    for name in ("lateral_deviation_upper", "lateral_deviation_lower", "lateral_deviation_slack"):
        mask[groups[name], n_moves] = True
    return mask


@njit(cache=True)
def _condense_response(
    response: np.ndarray,
    weighted: np.ndarray,
    q_diag: np.ndarray,
    input_hessian: np.ndarray,
    template: np.ndarray,
    output_rows: np.ndarray,
    qs: np.ndarray,
    hessian: np.ndarray,
    a: np.ndarray,
) -> None:
    """The condensing's parts that depend on S only (section 4.2), in one call.

    With S_w the weighted outputs' rows of S stacked step by step (row ``i n_w + w``): ``qs = Q
    S_w`` and ``hessian = S_w^T Q S_w + R`` (the product in :func:`blas_order_matmul`'s order);
    the constraint matrix is its template with, for each of the :data:`OUTPUT_ROW_GROUPS`
    ``(first row, output, ...)``, row i - 1 of the group holding ``S[i-1, output, :]``."""
    n_p = response.shape[0]
    n_w = weighted.size
    moves = response.shape[2]
    s_w = np.empty((n_p * n_w, moves))
    for i in range(n_p):
        for w in range(n_w):
            row = i * n_w + w
            output = weighted[w]
            for j in range(moves):
                s_w[row, j] = response[i, output, j]
                qs[row, j] = q_diag[row] * s_w[row, j]
    blas_order_transposed_matmul(s_w, qs, hessian)
    for move in range(moves):
        for other in range(moves):
            hessian[move, other] = hessian[move, other] + input_hessian[move, other]
    a[:] = template
    for group in range(output_rows.shape[0]):
        start, output = output_rows[group, 0], output_rows[group, 1]
        for i in range(n_p):
            for j in range(moves):
                a[start + i, j] = response[i, output, j]


@njit(cache=True)
def _condense_free_response(
    free: np.ndarray,
    reference: np.ndarray,
    weighted: np.ndarray,
    lower_template: np.ndarray,
    upper_template: np.ndarray,
    output_rows: np.ndarray,
    output_bounds: np.ndarray,
    angle_rows: np.ndarray,
    angle_bounds: np.ndarray,
    angle_rate_cumsum: np.ndarray,
    previous_angles: np.ndarray,
    error: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> None:
    """The condensing's parts that depend on the free response, in one call: ``error = R -
    free`` of the weighted outputs (row ``i n_w + w``), and the bounds from their templates with
    the wheel-angle rows of each axle (``|u(k+j)| <= bound``, after a reset outside the bound the
    fastest return: ``max(bound, |u(k-1)| - cumulative rate bound)``, minus u(k-1)) and for each
    of the :data:`OUTPUT_ROW_GROUPS` ``(first row, output, lower side, upper side)`` with bound
    b the bounds ``-b - free[i-1, output]`` and ``b - free[i-1, output]`` of row i - 1 on its
    bounded sides (the unbounded side keeps the template's infinity)."""
    n_p = free.shape[0]
    n_w = weighted.size
    for i in range(n_p):
        for w in range(n_w):
            error[i * n_w + w] = reference[i, w] - free[i, weighted[w]]
    lower[:] = lower_template
    upper[:] = upper_template
    for axle in range(angle_rows.size):
        previous = previous_angles[axle]
        for j in range(angle_rate_cumsum.shape[1]):
            bound = max(angle_bounds[axle], abs(previous) - angle_rate_cumsum[axle, j])
            lower[angle_rows[axle] + j] = -bound - previous
            upper[angle_rows[axle] + j] = bound - previous
    for group in range(output_rows.shape[0]):
        start, output, has_lower, has_upper = output_rows[group]
        bound = output_bounds[group]
        for i in range(n_p):
            row = start + i
            if has_lower:
                lower[row] = -bound - free[i, output]
            if has_upper:
                upper[row] = bound - free[i, output]


@njit(cache=True)
def _front_tick(
    rebuild_model: bool,
    rebuild_response: bool,
    a_cont: np.ndarray,
    b_cont: np.ndarray,
    sample_time_s: float,
    c4: np.ndarray,
    d4: np.ndarray,
    lf_m: float,
    vx: float,
    preview_distance_m: float,
    side_slip_per_yaw_rate_s: float,
    input_lag: np.ndarray,
    toeplitz_index: np.ndarray,
    weighted: np.ndarray,
    q_diag: np.ndarray,
    input_hessian: np.ndarray,
    template: np.ndarray,
    output_rows: np.ndarray,
    doublings: np.ndarray,
    input_powers: np.ndarray,
    c: np.ndarray,
    d_demand: np.ndarray,
    input_outputs: np.ndarray,
    step: np.ndarray,
    response: np.ndarray,
    qs: np.ndarray,
    hessian: np.ndarray,
    a: np.ndarray,
    state: np.ndarray,
    previous_steer_rad: float,
    demand_radps: np.ndarray,
    free: np.ndarray,
    reference: np.ndarray,
    lower_template: np.ndarray,
    upper_template: np.ndarray,
    output_bounds: np.ndarray,
    angle_rows: np.ndarray,
    angle_bounds: np.ndarray,
    angle_rate_cumsum: np.ndarray,
    previous_angles: np.ndarray,
    error: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> None:
    """A front (or scheduled rear) steering tick's model, prediction and condensing in one call:
    with ``rebuild_model`` :func:`fill_front_model_inputs`, with ``rebuild_response``
    :func:`fill_front_input_response` and :func:`_condense_response` (S, Q S_w, N, A), then
    :func:`fill_front_free_response` and :func:`_condense_free_response`."""
    if rebuild_model:
        fill_front_model_inputs(a_cont, b_cont, sample_time_s, doublings, input_powers)
    if rebuild_response:
        fill_front_input_response(
            input_powers, c4, d4, lf_m, vx, input_lag, c, d_demand, input_outputs, step, response
        )
        _condense_response(response, weighted, q_diag, input_hessian, template, output_rows, qs, hessian, a)
    fill_front_free_response(
        doublings, c, d_demand, input_outputs, step, state, previous_steer_rad, demand_radps, toeplitz_index,
        vx, preview_distance_m, side_slip_per_yaw_rate_s, free, reference,
    )
    _condense_free_response(
        free, reference, weighted, lower_template, upper_template, output_rows, output_bounds, angle_rows,
        angle_bounds, angle_rate_cumsum, previous_angles, error, lower, upper,
    )


class CondensedQpBuilder:
    """Builds each tick's :class:`CondensedQp` (model update included); static parts once."""

    def __init__(self, bicycle: LinearBicycle, config: MpcConfig) -> None:
        self.bicycle = bicycle
        self.config = config
        n_p, n_c = config.prediction_horizon, config.control_horizon
        self.free_rear = config.rear_steering == "free"
        n_moves = 2 * n_c if self.free_rear else n_c
        self.predictor = Predictor(n_p, n_c)
        self.groups = constraint_layout(n_p, n_c, self.free_rear)
        rows = max(group.stop for group in self.groups.values())
        if self.free_rear:
            weights = np.append(config.output_weights, config.weight_side_slip)
            self._weighted = np.array(FREE_REAR_WEIGHTED_OUTPUTS)
        else:
            weights = config.output_weights
            self._weighted = np.arange(NUM_WEIGHTED_OUTPUTS)
        self._q_diag = np.tile(weights, n_p)
        self._lower_ones = np.tril(np.ones((n_c, n_c)))
        self._input_hessian = config.weight_input_change * np.eye(n_c) + config.weight_input * (
            self._lower_ones.T @ self._lower_ones
        )
        self._rate = np.full(n_c, config.max_front_wheel_angle_change_rad)
        self._rate_cumsum = np.cumsum(self._rate)
        template = np.zeros((rows, n_moves + 1))
        g = self.groups
        template[g["front_wheel_angle"], :n_c] = self._lower_ones
        template[g["front_wheel_angle_rate"], :n_c] = np.eye(n_c)
        template[g["lateral_deviation_upper"], n_moves] = -1.0
        template[g["lateral_deviation_lower"], n_moves] = 1.0
        template[g["lateral_deviation_slack"], n_moves] = 1.0
        lower = np.full(rows, -np.inf)
        upper = np.full(rows, np.inf)
        lower[g["front_wheel_angle_rate"]] = -self._rate
        upper[g["front_wheel_angle_rate"]] = self._rate
        lower[g["lateral_deviation_slack"]] = 0.0
        scale = np.empty(rows)
        scale[g["front_wheel_angle"]] = config.max_front_wheel_angle_rad
        scale[g["front_wheel_angle_rate"]] = config.max_front_wheel_angle_change_rad
        for name in ("lateral_deviation_upper", "lateral_deviation_lower", "lateral_deviation_slack"):
            scale[g[name]] = max(config.max_lateral_deviation_m, 1.0e-3)
        scale[g["front_slip_angle"]] = config.max_front_slip_angle_rad
        output_groups = OUTPUT_ROW_GROUPS
        if self.free_rear:
            output_groups = FREE_REAR_OUTPUT_ROW_GROUPS
            rear_moves = slice(n_c, n_moves)
            hessian = np.zeros((n_moves, n_moves))
            hessian[:n_c, :n_c] = self._input_hessian
            hessian[rear_moves, rear_moves] = config.weight_rear_input_change * np.eye(n_c)
            self._input_hessian = hessian
            self._rear_rate = np.full(n_c, config.max_rear_wheel_angle_change_rad)
            self._rear_rate_cumsum = np.cumsum(self._rear_rate)
            template[g["rear_wheel_angle"], rear_moves] = self._lower_ones
            template[g["rear_wheel_angle_rate"], rear_moves] = np.eye(n_c)
            lower[g["rear_wheel_angle_rate"]] = -self._rear_rate
            upper[g["rear_wheel_angle_rate"]] = self._rear_rate
            scale[g["rear_wheel_angle"]] = config.max_rear_wheel_angle_rad
            scale[g["rear_wheel_angle_rate"]] = config.max_rear_wheel_angle_change_rad
            scale[g["rear_slip_angle"]] = config.max_rear_slip_angle_rad
        self._template = template
        rate_groups = [name for name in ("front_wheel_angle_rate", "rear_wheel_angle_rate") if name in g]
        self._move_rates = np.concatenate([upper[g[name]] for name in rate_groups])
        self._lower, self._upper = lower, upper
        self._scale = scale
        # The output-bound groups: first row, predicted output, bound (the yaw rate's is set
        # per tick), and which sides are bounded.
        self._output_rows = np.array([
            (g[name].start, output, lower_side, upper_side)
            for name, (output, lower_side, upper_side) in output_groups.items()
        ], dtype=np.int64)
        output_bounds = {
            "lateral_deviation_upper": config.max_lateral_deviation_m,
            "lateral_deviation_lower": config.max_lateral_deviation_m,
            "yaw_rate": math.nan,
            "front_slip_angle": config.max_front_slip_angle_rad,
            "rear_slip_angle": config.max_rear_slip_angle_rad,
        }
        self._output_bounds = np.array([output_bounds[name] for name in output_groups])
        self._yaw_rate_bound = list(output_groups).index("yaw_rate")
        self._group_starts = np.array([rows.start for rows in g.values()], dtype=np.int64)
        # The wheel-angle groups per axle: first row, angle bound, cumulative rate bound.
        axles = [(g["front_wheel_angle"].start, config.max_front_wheel_angle_rad, self._rate_cumsum)]
        if self.free_rear:
            axles.append(
                (g["rear_wheel_angle"].start, config.max_rear_wheel_angle_rad, self._rear_rate_cumsum)
            )
        self._angle_rows = np.array([row for row, _, _ in axles], dtype=np.int64)
        self._angle_bounds = np.array([bound for _, bound, _ in axles])
        self._angle_rate_cumsum = np.array([cumsum for _, _, cumsum in axles])
        # The front model's parts kept between ticks (:meth:`_front_model_parts`), their keys, and
        # the work arrays they live in (the model's own, overwritten when it changes).
        self._model_key: tuple[float, float] | None = None
        self._response_key: tuple[float, float, float] | None = None
        n_out, n_state = FRONT_SLIP_ANGLE + 1, 4
        self._doublings = np.empty((doubling_count(n_p), n_state, n_state))
        self._input_powers = np.empty((n_p + 1, n_state, 2))
        self._c = np.empty((n_out, n_state))
        self._d_demand = np.empty(n_out)
        self._input_outputs = np.empty((n_p + 1, n_out, 2))
        self._step = np.empty((n_p + 1, n_out))
        self._continuous = (np.zeros((n_state, n_state)), np.zeros((n_state, 2)))
        self._outputs = (np.zeros((n_state, n_state)), np.zeros((n_state, 2)))
        self._side_slip_per_yaw_rate = math.nan
        self._condensed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        # Compiles (or loads from numba's cache) the numba kernels now rather than on the first tick.
        self.build(np.zeros(4), 0.0, 10.0, 0.0, np.zeros(n_p))

    def _predict(
        self,
        model: DiscreteErrorModel | None,
        state: np.ndarray,
        previous_steer_rad: float,
        vx_mps: float,
        preview_distance_m: float,
        demand_radps: np.ndarray,
        rear_ratio: float,
        previous_rear_rad: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(free outputs, S, references) from a given model, or with free rear steering."""
        cfg = self.config
        n_p = cfg.prediction_horizon
        if self.free_rear:
            if model is None:
                model = build_free_rear_error_model(
                    self.bicycle, vx_mps, preview_distance_m, cfg.sample_time_s
                )
            free, response = self.predictor.predict(
                model, state, previous_steer_rad, demand_radps, previous_rear_rad
            )
            # The target is zero side-slip, so exact tracking has dphi = 0.
            reference = np.zeros((n_p, len(FREE_REAR_WEIGHTED_OUTPUTS)))
            reference[:, :NUM_WEIGHTED_OUTPUTS] = reference_outputs(
                self.bicycle, vx_mps, preview_distance_m, demand_radps, 0.0
            )
            return free, response, reference
        assert model is not None
        free, response = self.predictor.predict(model, state, previous_steer_rad, demand_radps)
        slip_per_yaw_rate = self.bicycle.side_slip_per_yaw_rate_s(vx_mps, rear_ratio)
        reference = reference_outputs(
            self.bicycle, vx_mps, preview_distance_m, demand_radps, slip_per_yaw_rate
        )
        return free, response, reference

    def _front_model_parts(
        self, vx_model_mps: float, preview_distance_m: float, rear_ratio: float
    ) -> tuple[bool, bool, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Front or scheduled rear steering: whether this tick rebuilds the discretised model and
        whether S with it, and the arrays of (S, Q S_w, N, constraint matrix).

        The discretised model and its input roll-out depend on the model speed and the rear
        ratio only, C, D, S and with them N, Q S_w and the constraint matrix on the preview
        distance too: each is rebuilt when its inputs change (the same values either way; a
        tick at the last tick's V_x and L_eff skips them). S, Q S_w, N and A are then new
        arrays, not the last ones overwritten: earlier ticks' QPs hold those."""
        model_key = (vx_model_mps, rear_ratio)
        rebuild_model = model_key != self._model_key
        if rebuild_model:
            self._continuous = self.bicycle.error_dynamics(vx_model_mps, rear_ratio)
            self._side_slip_per_yaw_rate = self.bicycle.side_slip_per_yaw_rate_s(vx_model_mps, rear_ratio)
            self._model_key = model_key
        response_key = (vx_model_mps, rear_ratio, preview_distance_m)
        rebuild_response = rebuild_model or self._condensed is None or response_key != self._response_key
        if rebuild_response:
            self._outputs = self.bicycle.error_outputs(vx_model_mps, preview_distance_m, rear_ratio)
            n_p, n_moves = self.config.prediction_horizon, self._input_hessian.shape[0]
            self._condensed = (
                np.empty((n_p, FRONT_SLIP_ANGLE + 1, n_moves)), np.empty((self._q_diag.size, n_moves)),
                np.empty((n_moves, n_moves)), np.empty_like(self._template),
            )
            self._response_key = response_key
        assert self._condensed is not None
        return rebuild_model, rebuild_response, self._condensed

    def build(
        self,
        state: np.ndarray,
        previous_steer_rad: float,
        vx_mps: float,
        preview_distance_m: float,
        demand_radps: np.ndarray,
        model: DiscreteErrorModel | None = None,
        rear_ratio: float = 0.0,
        previous_rear_rad: float = 0.0,
    ) -> CondensedQp:
        """The QP for state x(k), u(k-1) = ``previous_steer_rad`` and the previewed demand
        phi_dot_des(k..k+Np-1); the model is rebuilt for V_x and L_eff unless given. The rear
        axle follows ``rear_ratio`` times the front angle (the steering mode's schedule); with
        free rear steering it is a decision variable from u_r(k-1) = ``previous_rear_rad``."""
        cfg = self.config
        n_p, n_c = cfg.prediction_horizon, cfg.control_horizon
        if demand_radps.shape != (n_p,):
            raise ValueError(f"demand_radps must have {n_p} values, got shape {demand_radps.shape}")
        n_moves = self._input_hessian.shape[0]
        error = np.empty(self._q_diag.size)
        lower = np.empty_like(self._lower)
        upper = np.empty_like(self._upper)
        yaw_max = cfg.yaw_rate_limit_radps(vx_mps)
        bounds = self._output_bounds
        bounds[self._yaw_rate_bound] = yaw_max
        previous = np.array([previous_steer_rad, previous_rear_rad][: self._angle_rows.size], dtype=float)
        bound_parts = (
            self._lower, self._upper, bounds, self._angle_rows, self._angle_bounds, self._angle_rate_cumsum,
            previous, error, lower, upper,
        )
        if self.free_rear or model is not None:
            free, response, reference = self._predict(
                model, state, previous_steer_rad, vx_mps, preview_distance_m, demand_radps, rear_ratio,
                previous_rear_rad,
            )
            qs = np.empty((self._q_diag.size, n_moves))
            hessian = np.empty((n_moves, n_moves))
            a = np.empty_like(self._template)
            _condense_response(
                response, self._weighted, self._q_diag, self._input_hessian, self._template,
                self._output_rows, qs, hessian, a,
            )
            _condense_free_response(
                free, reference, self._weighted, self._lower, self._upper, self._output_rows, bounds,
                self._angle_rows, self._angle_bounds, self._angle_rate_cumsum, previous, error, lower, upper,
            )
        else:
            vx_model = float(model_speed_mps(vx_mps))
            preview_m = float(preview_distance_m)
            rebuild_model, rebuild_response, (response, qs, hessian, a) = self._front_model_parts(
                vx_model, preview_m, rear_ratio
            )
            free = np.empty((n_p, FRONT_SLIP_ANGLE + 1))  # the front model's five outputs
            reference = np.empty((n_p, NUM_WEIGHTED_OUTPUTS))
            predictor = self.predictor
            _front_tick(
                rebuild_model, rebuild_response, *self._continuous, cfg.sample_time_s, *self._outputs,
                self.bicycle.lf_m, vx_model, preview_m, self._side_slip_per_yaw_rate, predictor.input_lag,
                predictor.toeplitz_index, self._weighted, self._q_diag, self._input_hessian, self._template,
                self._output_rows, self._doublings, self._input_powers, self._c, self._d_demand,
                self._input_outputs, self._step, response, qs, hessian, a, state, float(previous_steer_rad),
                demand_radps, free, reference, *bound_parts,
            )
        gradient = 2.0 * (qs.T @ error)
        constant = float(error @ (self._q_diag * error))
        if cfg.weight_input:
            # ||U||_Ru with U = Gamma u(k-1) + Lambda dU (front angle only).
            gradient[:n_c] -= 2.0 * cfg.weight_input * previous_steer_rad * self._lower_ones.sum(axis=0)
            constant += cfg.weight_input * n_c * previous_steer_rad**2
        g = self.groups
        scale = self._scale.copy()
        scale[g["yaw_rate"]] = yaw_max

        return CondensedQp(
            hessian, gradient, constant, cfg.slack_weight, a, lower, upper, g, scale,
            float(previous_steer_rad), free, response, reference, float(previous_rear_rad),
            self.free_rear, self._move_rates, self._group_starts,
        )


def build_condensed_qp(
    bicycle: LinearBicycle,
    config: MpcConfig,
    state: np.ndarray,
    previous_steer_rad: float,
    vx_mps: float,
    preview_distance_m: float,
    demand_radps: np.ndarray,
) -> CondensedQp:
    """One-off convenience: :meth:`CondensedQpBuilder.build` with a fresh builder."""
    return CondensedQpBuilder(bicycle, config).build(
        np.asarray(state, dtype=float), previous_steer_rad, vx_mps, preview_distance_m,
        np.asarray(demand_radps, dtype=float),
    )


def unconstrained_input_changes(hessian_n: np.ndarray, gradient_m: np.ndarray) -> np.ndarray:
    """The paper's unconstrained optimum dU = 1/2 N^-1 M (section 4.2, last equation)."""
    return 0.5 * np.linalg.solve(hessian_n, gradient_m)


@dataclass(frozen=True)
class QpSolution:
    """One solve's outcome (``input_changes`` are zeros and ``objective`` NaN unless accepted)."""

    status: str
    accepted: bool
    input_changes: np.ndarray
    slack: float
    iterations: int
    objective: float
    primal: np.ndarray
    dual: np.ndarray
    #: True when the hard problem was infeasible and this is the soft (slack) problem's result.
    hard_infeasible: bool = False


@njit(cache=True)
def _osqp_data(
    hessian: np.ndarray,
    gradient: np.ndarray,
    constraint_matrix: np.ndarray,
    lower_bounds: np.ndarray,
    upper_bounds: np.ndarray,
    p_rows: np.ndarray,
    p_cols: np.ndarray,
    a_rows: np.ndarray,
    a_cols: np.ndarray,
    slack_entries_start: int,
    cost_scale: float,
    slack_weight: float,
    slack_scale: float,
    pinned_slack_row: int,
    infinity: float,
    q: np.ndarray,
    p_x: np.ndarray,
    a_x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> None:
    """One solve's OSQP data in place (:meth:`OsqpCondensedSolver.solve_once`): q = -c M,
    P's values 2 c N (upper triangle, CSC order) and 2 c rho s^2 for the slack, A's values in
    CSC order with the slack column times s, the bounds clipped to OSQP's infinity and the slack
    row's upper bound 0 when ``pinned_slack_row`` >= 0 (c the cost scale, s the slack scale)."""
    for i in range(gradient.size):
        q[i] = -cost_scale * gradient[i]
    twice_scale = 2.0 * cost_scale
    for e in range(p_rows.size):
        p_x[e] = twice_scale * hessian[p_rows[e], p_cols[e]]
    p_x[p_rows.size] = twice_scale * slack_weight * slack_scale**2
    for e in range(a_rows.size):
        a_x[e] = constraint_matrix[a_rows[e], a_cols[e]]
    for e in range(slack_entries_start, a_rows.size):
        a_x[e] = a_x[e] * slack_scale
    for row in range(lower.size):
        lower[row] = max(lower_bounds[row], -infinity)
        upper[row] = min(upper_bounds[row], infinity)
    if pinned_slack_row >= 0:
        upper[pinned_slack_row] = 0.0


class OsqpCondensedSolver:
    """OSQP set up once for the fixed sparsity of the QP; each solve updates values only
    (q, l, u, and the values of P and A) and warm-starts from the last accepted solution.

    The objective is divided by R (``weight_input_change``) before it reaches OSQP, so that the
    absolute dual tolerance is measured in units of the input-change cost: the condensed Hessian
    spans about four decades (R up to S^T Q S), and a purely relative dual tolerance would leave
    the weakly determined late moves inaccurate.
    """

    def __init__(self, config: MpcConfig) -> None:
        self.config = config
        n_p, n_c = config.prediction_horizon, config.control_horizon
        free_rear = config.rear_steering == "free"
        n_c = 2 * n_c if free_rear else n_c  # from here on: the number of moves
        self._n = n_c + 1
        self._cost_scale = 1.0 / config.weight_input_change
        layout = constraint_layout(n_p, config.control_horizon, free_rear)
        self._slack_row = layout["lateral_deviation_slack"].start
        self._a_mask = constraint_sparsity(n_p, config.control_horizon, free_rear)
        self._p_mask = np.triu(np.ones((self._n, self._n), dtype=bool))
        self._p_mask[:n_c, n_c] = False  # dU and eps are not coupled in the cost
        # The non-zeros in CSC data order (column by column) as flat positions in the row-major
        # dense matrices they are taken from: A from the QP's constraint matrix, P's dU block
        # (its upper triangle) from N; P's last entry is the slack's own (n_c, n_c) entry.
        self._a_rows, self._a_cols = np.nonzero(self._a_mask.T)[::-1]
        # CSC data position of the slack column's first entry (the last column: the last entries).
        self._slack_entries_start = self._a_rows.size - int(self._a_mask[:, n_c].sum())
        self._p_rows, self._p_cols = np.nonzero(self._p_mask[:n_c, :n_c].T)[::-1]
        self._p_x = np.empty(self._p_rows.size + 1)
        self._a_x = np.empty(self._a_rows.size)
        self._q = np.zeros(self._n)
        rows = self._a_mask.shape[0]
        self._l = np.empty(rows)
        self._u = np.empty(rows)
        self._solver: osqp.OSQP | None = None
        self._warm: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _csc(mask: np.ndarray, values: np.ndarray) -> sparse.csc_matrix:
        """CSC matrix with the given structural pattern (explicit zeros kept)."""
        rows, cols = mask.shape
        indptr = np.concatenate(([0], np.cumsum(mask.sum(axis=0))))
        indices = np.nonzero(mask.T)[1]
        return sparse.csc_matrix((values, indices, indptr), shape=(rows, cols))

    def forget_warm_start(self) -> None:
        """Do not warm-start the next solve from the last solution (after a reset)."""
        self._warm = None

    def solve(self, qp: CondensedQp) -> QpSolution:
        """The hard problem (eps = 0) first; if it is primal infeasible, the soft one. The hard
        solve is skipped when :meth:`CondensedQp.lateral_deviation_bound_unreachable` already
        proves it infeasible."""
        if qp.lateral_deviation_bound_unreachable():
            return dataclasses.replace(self.solve_once(qp, allow_slack=True), hard_infeasible=True)
        hard = self.solve_once(qp, allow_slack=False)
        if hard.status not in INFEASIBLE_STATUSES:
            return hard
        soft = self.solve_once(qp, allow_slack=True)
        return dataclasses.replace(soft, iterations=hard.iterations + soft.iterations, hard_infeasible=True)

    def solve_once(self, qp: CondensedQp, allow_slack: bool) -> QpSolution:
        """One OSQP solve; with ``allow_slack=False`` the slack is pinned to 0 (the hard problem)."""
        n_c = self._n - 1
        slack_scale = SLACK_VARIABLE_SCALE if allow_slack else 1.0
        q, p_x, a_x, lower, upper = self._q, self._p_x, self._a_x, self._l, self._u
        _osqp_data(
            qp.hessian_n, qp.gradient_m, qp.constraint_matrix, qp.lower, qp.upper, self._p_rows, self._p_cols,
            self._a_rows, self._a_cols, self._slack_entries_start, self._cost_scale, float(qp.slack_weight),
            float(slack_scale), -1 if allow_slack else self._slack_row, _OSQP_INFTY,
            q, p_x, a_x, lower, upper,
        )
        if self._solver is None:
            cfg = self.config
            settings = dict(OSQP_FIXED_SETTINGS)
            settings.update(
                eps_abs=cfg.solver_eps_abs, eps_rel=cfg.solver_eps_rel, max_iter=cfg.solver_max_iterations
            )
            if cfg.solver_time_limit_s > 0.0:  # OSQP's own default (1e10 s) means no limit
                settings["time_limit"] = cfg.solver_time_limit_s
            self._solver = osqp.OSQP()
            self._solver.setup(
                self._csc(self._p_mask, p_x.copy()), q, self._csc(self._a_mask, a_x.copy()), lower, upper,
                **settings,
            )
            if not all(hasattr(getattr(self._solver, "_solver", None), name)
                       for name in ("update_data_vec", "update_data_mat", "warm_start", "solve")):
                raise RuntimeError(
                    f"osqp {osqp.__version__}: its wrapper has no extension solver (OSQP._solver) "
                    "with the calls each tick makes; the MPC runs with the osqp of requirements.lock"
                )
        else:
            # The wrapper's own update and solve go to its extension solver (``OSQP._solver``)
            # after per-call work this QP does not need (clipping bounds already clipped,
            # copies kept for derivatives, a namespace of every info field): called directly,
            # the same C calls in the same order, hence the same iterates.
            self._solver._solver.update_data_vec(q=q, l=lower, u=upper)
            self._solver._solver.update_data_mat(P_x=p_x, P_i=None, A_x=a_x, A_i=None)
        extension = self._solver._solver
        if self._warm is not None:
            # From the last accepted solution (OSQP would otherwise start from a failed iterate).
            x_warm = self._warm[0].copy()
            x_warm[n_c] /= slack_scale  # stored in metres
            extension.warm_start(x_warm, self._warm[1])
        extension.solve()
        info = extension.info
        status = str(info.status)
        primal = np.array(extension.solution.x, dtype=float)
        dual = np.array(extension.solution.y, dtype=float)
        # (On the few values a Python loop costs less than numpy's calls.)
        accepted = status in ACCEPTED_STATUSES and all(map(math.isfinite, primal.tolist()))
        if accepted:
            primal[n_c] *= slack_scale
            self._warm = (primal, dual)
            du = primal[:n_c]
            slack = max(float(primal[n_c]), 0.0) if allow_slack else 0.0
            objective = qp.objective(du, slack)
        else:
            du, slack, objective = np.zeros(n_c), 0.0, math.nan
        return QpSolution(status, accepted, du, slack, int(info.iter), objective, primal, dual)
