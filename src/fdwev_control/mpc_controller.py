"""MPC path-tracking controller (paper, section 4.2) on OSQP.

The paper's linear 2-DOF lateral error model (section 2, state and output equations, from
:class:`fdwev_common.lateral_model.LinearBicycle`) with

* states ``x = [dy, y_dot, dphi, phi_dot]`` (path offset seen from the vehicle, body lateral
  velocity, heading error phi_des - phi, yaw rate), paper signs: ``dy = -lateral_deviation_m`` and
  ``dphi = -heading_error_rad`` of :mod:`fdwev_common.path_geometry`;
* inputs ``u = [delta_f, phi_dot_des]``: the front wheel angle (the decision) and the path's yaw-rate
  demand (a known disturbance, previewed);
* outputs ``z = [dy, dphi, y_L2slipcomp, phi_dot]`` (weighted by Q) plus, for the constraint only,
  the front tyre slip angle ``alpha_f = delta_f - (y_dot + l_f phi_dot) / V_x``.

Each tick the model is rebuilt for the current V_x and preview distance L_eff and discretised
exactly (zero-order hold, matrix exponential of the augmented matrix) at T = 0.05 s. The
condensed problem in the input changes dU (paper: ``V = C - dU^T M + dU^T N dU``) plus one slack
variable is solved by OSQP, which is set up once; later ticks update only values (q, l, u, P, A
with unchanged sparsity) and warm-start from the last good solution.

Decisions the paper leaves open (documented here and in the README of the controller):

Timing of the outputs
    ``z(k+i) = C x(k+i) + D u(k+i-1)``, i = 1..Np: the feedthrough uses the input held over the
    interval that ends at sample k+i (the left limit of the zero-order-hold input), so the slip
    angle constrained at k+i is the tyre's slip angle at that instant. Inputs are held after the
    control horizon: ``u(k+j) = u(k+Nc-1)`` for j >= Nc.
Output references
    The outputs the model produces when the vehicle follows the path exactly in steady state:
    ``dy_ref = 0``; ``dphi_ref = k_slip * phi_dot_des`` (the body side-slip angle the car needs to
    corner, ``k_slip = G_{delta_f,y_dot} / (V_x G_{delta_f,phi_dot})``; with 0 the model can only
    hold dphi = 0 by drifting sideways); ``phi_dot_ref = phi_dot_des``;
    ``y_L2slipcomp_ref = L_eff^2 phi_dot_des / (2 V_x)`` (the path's own bend over L_eff, so the
    penalised part is ``dy + L_eff (dphi - beta delta_f)``). On exact steady tracking every output
    error is zero; a zero reference on y_L2slipcomp would pull the car inside every bend by about
    L_eff^2 kappa / 2.
Yaw-rate demand preview
    ``phi_dot_des(k+i) = kappa(s_i) * v_i`` along the predicted arc length
    ``s_{i+1} = s_i + v_i T`` from the vehicle's projection; ``v_i`` is the current V_x plus the
    change of the planned speed profile from here to s_i (the profile's shape anchored at the
    actual speed). Beyond the path's end the path runs straight on (kappa = 0).
The soft lateral-deviation bound
    Applies to the predicted current deviation ``dy`` (the first output, the quantity the paper
    reports as "lateral deviation") at every prediction step i = 1..Np:
    ``-0.5 - eps <= dy(k+i) <= 0.5 + eps``, eps >= 0, one slack for the horizon. The slack costs
    ``slack_weight * eps^2`` (the paper's 1000) plus ``slack_linear_weight * eps``: the linear term
    makes it an exact penalty, so eps stays 0 whenever the hard problem is feasible and measures
    the least violation otherwise (with the quadratic term alone the slack would engage on every
    active bound). The yaw-rate bound ``|phi_dot| <= 0.85 mu g / V_x`` and the slip-angle bound
    ``|alpha_f| <= 2.5 deg`` are hard on i = 1..Np; the wheel angle (+-20 deg) and its change
    (+-0.47 deg per T) are hard on the Nc moves.
Control period versus model step
    The tracker calls :meth:`MpcTracker.step` every odometry sample (0.02 s by default) while the
    model step is T = 0.05 s. Every call solves a fresh problem from the current state and applies
    its first move u(k) (the QP's own decision, not an interpolation); the first move's rate
    bound is scaled by ``min(dt / T, 1)`` (dt from the stamps) so the per-T rate limit also holds
    in real time, and later moves keep the full per-T bound. On the first call after
    :meth:`MpcTracker.reset` dt is unknown and the full per-T bound applies once.
Fallback
    On primal/dual infeasibility, maximum iterations, time limit, a non-finite solution or a
    non-finite input, the command comes from the last good plan shifted in time (the move planned
    for the current instant), clipped to the angle and real-time rate limits; past the plan's end
    its last angle is held. ``TrackingOutput.fallback_used`` and ``solver_status`` say so. A state
    that already violates a hard output bound (e.g. a yaw rate beyond the limit) makes the hard
    problem infeasible on every tick until the state recovers: the command then holds the plan.
Solver time limit
    ``solver_time_limit_s = 0`` (default) disables OSQP's wall-clock limit so that the result
    never depends on the machine's load (determinism); ``solver_max_iterations`` bounds the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sparse

from fdwev_common.lateral_model import MIN_MODEL_SPEED_MPS, LinearBicycle
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import GRAVITY_MPS2, VehicleParams
from fdwev_control.tracking import TrackingInput, TrackingOutput

#: Predicted outputs: the four weighted outputs of the paper, then the slip angle (constraint only).
OUTPUT_NAMES = ("lateral_deviation", "heading_error", "preview_deviation", "yaw_rate", "front_slip_angle")
NUM_WEIGHTED_OUTPUTS = 4
_DY, _DPHI, _YL2, _YAW, _SLIP = range(5)

#: Constraint groups of the QP, in row order (names reported in ``active_constraints``).
CONSTRAINT_GROUPS = (
    "front_wheel_angle",
    "front_wheel_angle_rate",
    "lateral_deviation_upper",
    "lateral_deviation_lower",
    "lateral_deviation_slack",
    "yaw_rate",
    "front_slip_angle",
)

#: A safety clip of the command larger than this is reported in ``active_constraints`` [rad].
_CLIP_REPORT_RAD = 1.0e-7

#: OSQP statuses whose solution is used; anything else falls back to the shifted plan.
ACCEPTED_STATUSES = ("solved", "solved inaccurate")


@dataclass(frozen=True)
class MpcConfig:
    """The MPC's tunables; defaults are the paper's values (section 4.2 and 5)."""

    #: Model sample period T [s].
    sample_time_s: float = 0.05
    #: Prediction horizon N_p and control horizon N_c [steps].
    prediction_horizon: int = 25
    control_horizon: int = 10
    #: Q = diag(2000, 1000, 1000, 1000) on [dy, dphi, y_L2slipcomp, phi_dot].
    weight_lateral_deviation: float = 2000.0
    weight_heading_error: float = 1000.0
    weight_preview_deviation: float = 1000.0
    weight_yaw_rate: float = 1000.0
    #: R on the input changes dU [1/rad^2].
    weight_input_change: float = 1.5e5
    #: R_u on the absolute input U (in the paper's objective; no value given, so off).
    weight_input: float = 0.0
    #: Slack weight rho (quadratic, the paper's 1000) and the exact-penalty linear weight.
    slack_weight: float = 1000.0
    slack_linear_weight: float = 1.0e6
    #: Front wheel angle bound (the paper's simulations: 20 deg; 25 deg is the mechanical limit).
    max_front_wheel_angle_rad: float = math.radians(20.0)
    #: Front wheel angle change per sample_time_s.
    max_front_wheel_angle_change_rad: float = math.radians(0.47)
    #: Soft bound on the predicted lateral deviation dy [m].
    max_lateral_deviation_m: float = 0.5
    #: Lateral acceleration bound factor: |phi_dot| <= factor * mu * g / V_x.
    lateral_acceleration_factor: float = 0.85
    #: Road adhesion mu used by the yaw-rate bound.
    road_adhesion_mu: float = 0.85
    #: Front tyre slip angle bound.
    max_front_slip_angle_rad: float = math.radians(2.5)
    #: OSQP: iteration cap, wall-clock limit (0: none, deterministic), tolerances.
    solver_max_iterations: int = 4000
    solver_time_limit_s: float = 0.0
    solver_eps_abs: float = 1.0e-7
    solver_eps_rel: float = 1.0e-7

    def __post_init__(self) -> None:
        for name, (_, lo, hi) in PARAM_DOCS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"MpcConfig.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"MpcConfig.{name} must be finite, got {value}")
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                raise ValueError(f"MpcConfig.{name} must be within [{lo}, {hi}], got {value}")
        for name in ("prediction_horizon", "control_horizon", "solver_max_iterations"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"MpcConfig.{name} must be an integer, got {getattr(self, name)!r}")
        if self.control_horizon > self.prediction_horizon:
            raise ValueError(
                f"MpcConfig.control_horizon ({self.control_horizon}) must not exceed "
                f"prediction_horizon ({self.prediction_horizon})"
            )

    @property
    def output_weights(self) -> np.ndarray:
        """The diagonal of Q."""
        return np.array(
            [self.weight_lateral_deviation, self.weight_heading_error,
             self.weight_preview_deviation, self.weight_yaw_rate]
        )

    def yaw_rate_limit_radps(self, vx_mps: float) -> float:
        """0.85 mu g / V_x (the paper's lateral-acceleration bound as a yaw-rate bound)."""
        speed = max(abs(vx_mps), MIN_MODEL_SPEED_MPS)
        return self.lateral_acceleration_factor * self.road_adhesion_mu * GRAVITY_MPS2 / speed


#: ``{field: (description, min, max)}`` for the tracker node's ``mpc.<field>`` parameters.
PARAM_DOCS: dict[str, tuple[str, float | None, float | None]] = {
    "sample_time_s": ("MPC model sample period T [s]", 0.005, 0.5),
    "prediction_horizon": ("prediction horizon N_p [steps]", 1, 200),
    "control_horizon": ("control horizon N_c [steps], <= N_p", 1, 100),
    "weight_lateral_deviation": ("Q weight on the lateral deviation dy [1/m^2]", 0.0, 1.0e9),
    "weight_heading_error": ("Q weight on the heading error dphi [1/rad^2]", 0.0, 1.0e9),
    "weight_preview_deviation": ("Q weight on the preview deviation y_L2slipcomp [1/m^2]", 0.0, 1.0e9),
    "weight_yaw_rate": ("Q weight on the yaw-rate error [s^2/rad^2]", 0.0, 1.0e9),
    "weight_input_change": ("R weight on front wheel angle changes dU [1/rad^2]", 1.0e-6, 1.0e12),
    "weight_input": ("R_u weight on the front wheel angle U [1/rad^2]", 0.0, 1.0e12),
    "slack_weight": ("quadratic weight of the lateral-deviation slack [1/m^2]", 1.0e-6, 1.0e12),
    "slack_linear_weight": ("exact-penalty linear weight of the lateral-deviation slack [1/m]", 0.0, 1.0e12),
    "max_front_wheel_angle_rad": ("front wheel angle bound [rad] (mechanical limit 25 deg)", 0.0,
                                  math.radians(25.0)),
    "max_front_wheel_angle_change_rad": ("front wheel angle change bound per sample_time_s [rad]",
                                         1.0e-6, math.radians(25.0)),
    "max_lateral_deviation_m": ("soft bound on the predicted lateral deviation |dy| [m]", 0.0, 10.0),
    "lateral_acceleration_factor": ("yaw-rate bound factor: |phi_dot| <= f mu g / V_x", 0.01, 1.0),
    "road_adhesion_mu": ("road adhesion mu of the yaw-rate bound", 0.05, 1.5),
    "max_front_slip_angle_rad": ("front tyre slip angle bound [rad]", 1.0e-4, math.radians(15.0)),
    "solver_max_iterations": ("OSQP iteration cap per tick", 10, 100000),
    "solver_time_limit_s": ("OSQP wall-clock limit per tick [s], 0 = none (deterministic)", 0.0, 1.0),
    "solver_eps_abs": ("OSQP absolute tolerance", 1.0e-12, 1.0e-2),
    "solver_eps_rel": ("OSQP relative tolerance", 1.0e-12, 1.0e-2),
}


# -- the prediction model ----------------------------------------------------------------------------
@dataclass(frozen=True)
class DiscreteErrorModel:
    """The section-2 error model at one V_x and L_eff, discretised (ZOH) at T.

    ``x(k+1) = ad x(k) + b_steer delta_f(k) + b_demand phi_dot_des(k)``,
    ``z = c x + d_steer delta_f + d_demand phi_dot_des`` for the five :data:`OUTPUT_NAMES`.
    """

    vx_mps: float
    preview_distance_m: float
    sample_time_s: float
    ad: np.ndarray
    b_steer: np.ndarray
    b_demand: np.ndarray
    c: np.ndarray
    d_steer: np.ndarray
    d_demand: np.ndarray


def discretise_zoh(a: np.ndarray, b: np.ndarray, sample_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] T) = [[Ad, Bd], [0, I]]``."""
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a
    augmented[:n, n:] = b
    phi = scipy.linalg.expm(augmented * sample_time_s)
    return phi[:n, :n], phi[:n, n:]


def build_error_model(
    bicycle: LinearBicycle, vx_mps: float, preview_distance_m: float, sample_time_s: float
) -> DiscreteErrorModel:
    """Rebuild A, B, C, D (section 2) for this V_x and L_eff and discretise them at T."""
    vx = max(abs(vx_mps), MIN_MODEL_SPEED_MPS)
    a, b = bicycle.error_dynamics(vx)
    ad, bd = discretise_zoh(a, b, sample_time_s)
    c4, d4 = bicycle.error_outputs(vx, preview_distance_m)
    c = np.zeros((5, 4))
    d = np.zeros((5, 2))
    c[:4] = c4
    d[:4] = d4
    # Front tyre slip angle alpha_f = delta_f - (y_dot + l_f phi_dot) / V_x (linear tyre region).
    c[_SLIP, 1] = -1.0 / vx
    c[_SLIP, 3] = -bicycle.lf_m / vx
    d[_SLIP, 0] = 1.0
    return DiscreteErrorModel(
        vx, preview_distance_m, sample_time_s, ad, bd[:, 0].copy(), bd[:, 1].copy(),
        c, d[:, 0].copy(), d[:, 1].copy(),
    )


def input_change_response(
    model: DiscreteErrorModel, prediction_horizon: int, control_horizon: int
) -> np.ndarray:
    """S: the outputs' response to the input changes, shape (Np, 5, Nc).

    ``S[i-1, :, j]`` is the change of ``z(k+i)`` per unit ``dU_j`` (a step of delta_f from
    move j on, held beyond the control horizon): ``C sum_{p<i-j} Ad^p B + D`` for j <= i-1.
    """
    n_p, n_c = prediction_horizon, control_horizon
    step_state = np.zeros((n_p + 1, 4))  # Gamma_n = sum_{p<n} Ad^p b_steer
    term = model.b_steer.copy()
    for n in range(1, n_p + 1):
        step_state[n] = step_state[n - 1] + term
        term = model.ad @ term
    markov = step_state @ model.c.T + model.d_steer  # row n: output response n steps after a step
    markov[0] = 0.0
    lag = np.arange(1, n_p + 1)[:, None] - np.arange(n_c)[None, :]  # i - j
    response = markov[np.clip(lag, 0, n_p)]  # (Np, Nc, 5)
    response[lag <= 0] = 0.0
    return np.ascontiguousarray(response.transpose(0, 2, 1))


def free_response(
    model: DiscreteErrorModel, state: np.ndarray, previous_steer_rad: float, demand_radps: np.ndarray
) -> np.ndarray:
    """Outputs z(k+1..k+Np) with dU = 0 (delta_f held at u(k-1)) under the previewed demand.

    ``demand_radps[m]`` is phi_dot_des(k+m), m = 0..Np-1. Returns shape (Np, 5).
    """
    n_p = demand_radps.size
    states = np.empty((n_p, 4))
    x = np.asarray(state, dtype=float)
    steer_term = model.b_steer * previous_steer_rad
    for i in range(n_p):
        x = model.ad @ x + steer_term + model.b_demand * demand_radps[i]
        states[i] = x
    return states @ model.c.T + model.d_steer * previous_steer_rad + np.outer(demand_radps, model.d_demand)


def reference_outputs(
    bicycle: LinearBicycle, vx_mps: float, preview_distance_m: float, demand_radps: np.ndarray
) -> np.ndarray:
    """Output references r(k+1..k+Np) for [dy, dphi, y_L2slipcomp, phi_dot], shape (Np, 4).

    The outputs on exact steady tracking (see the module docstring); ``demand_radps[i-1]`` pairs
    with z(k+i), as in :func:`free_response`.
    """
    vx = max(abs(vx_mps), MIN_MODEL_SPEED_MPS)
    slip_per_yaw_rate_s = bicycle.lateral_velocity_gain(vx) / (vx * bicycle.yaw_rate_gain(vx))
    ref = np.zeros((demand_radps.size, NUM_WEIGHTED_OUTPUTS))
    ref[:, _DPHI] = slip_per_yaw_rate_s * demand_radps
    ref[:, _YL2] = preview_distance_m**2 * demand_radps / (2.0 * vx)
    ref[:, _YAW] = demand_radps
    return ref


def preview_yaw_rate_demand(
    path: ReferencePath, arc_length_m: float, vx_mps: float, sample_time_s: float, steps: int
) -> np.ndarray:
    """phi_dot_des(k+m) = kappa(s_m) v_m, m = 0..steps-1, along the predicted arc length.

    v_m is the current speed plus the planned-speed change from here to s_m; arc lengths advance
    by v_m T. Beyond the path's end the curvature is 0 (the path runs straight on).
    """
    speed_now = max(vx_mps, 0.0)
    offsets = np.arange(steps) * sample_time_s
    profile_here = float(np.interp(arc_length_m, path.s, path.speed))
    # First pass at the current speed to locate the speed profile; second pass integrates it.
    s_guess = arc_length_m + speed_now * offsets
    speeds = np.maximum(speed_now + np.interp(s_guess, path.s, path.speed) - profile_here, 0.0)
    arc = arc_length_m + np.concatenate(([0.0], np.cumsum(speeds[:-1]) * sample_time_s))
    curvature = np.interp(arc, path.s, path.curvature)
    curvature[arc > path.length_m] = 0.0
    return curvature * speeds


# -- the condensed QP --------------------------------------------------------------------------------
@dataclass
class CondensedQp:
    """One tick's QP in z = [dU (Nc), eps]: minimise ``dU^T N dU - dU^T M + w_q eps^2 + w_l eps``
    (+ ``constant``: the objective's dU-free part) subject to ``lower <= A z <= upper``.

    ``N``, ``M`` are the paper's (section 4.2, ``V = C - dU^T M + dU^T N dU``); the unconstrained
    optimum is :func:`unconstrained_input_changes`.
    """

    hessian_n: np.ndarray
    gradient_m: np.ndarray
    constant: float
    slack_quadratic_weight: float
    slack_linear_weight: float
    constraint_matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    #: Row slice of each constraint group (:data:`CONSTRAINT_GROUPS`).
    groups: dict[str, slice]
    previous_steer_rad: float
    free_outputs: np.ndarray
    response: np.ndarray
    reference: np.ndarray

    @property
    def num_moves(self) -> int:
        return self.hessian_n.shape[0]

    def objective(self, input_changes: np.ndarray, slack: float = 0.0) -> float:
        """V(k) at (dU, eps), including the constant part."""
        du = np.asarray(input_changes, dtype=float)
        return float(
            du @ self.hessian_n @ du - du @ self.gradient_m + self.constant
            + self.slack_quadratic_weight * slack**2 + self.slack_linear_weight * slack
        )

    def steering_sequence(self, input_changes: np.ndarray) -> np.ndarray:
        """Absolute front wheel angles u(k..k+Nc-1) of a dU sequence."""
        return self.previous_steer_rad + np.cumsum(input_changes)

    def predicted_outputs(self, input_changes: np.ndarray) -> np.ndarray:
        """z(k+1..k+Np), shape (Np, 5), for a dU sequence."""
        return self.free_outputs + self.response @ np.asarray(input_changes, dtype=float)


def constraint_layout(prediction_horizon: int, control_horizon: int) -> dict[str, slice]:
    """Row slices of the constraint groups (fixed for given horizons)."""
    sizes = {
        "front_wheel_angle": control_horizon,
        "front_wheel_angle_rate": control_horizon,
        "lateral_deviation_upper": prediction_horizon,
        "lateral_deviation_lower": prediction_horizon,
        "lateral_deviation_slack": 1,
        "yaw_rate": prediction_horizon,
        "front_slip_angle": prediction_horizon,
    }
    groups, row = {}, 0
    for name in CONSTRAINT_GROUPS:
        groups[name] = slice(row, row + sizes[name])
        row += sizes[name]
    return groups


def constraint_sparsity(prediction_horizon: int, control_horizon: int) -> np.ndarray:
    """Structural non-zeros of the constraint matrix (boolean, rows x (Nc + 1)); value-independent."""
    n_p, n_c = prediction_horizon, control_horizon
    groups = constraint_layout(n_p, n_c)
    rows = groups["front_slip_angle"].stop
    mask = np.zeros((rows, n_c + 1), dtype=bool)
    causal = (np.arange(n_p)[:, None] >= np.arange(n_c)[None, :])  # z(k+i) depends on dU_j, j <= i-1
    mask[groups["front_wheel_angle"], :n_c] = np.tril(np.ones((n_c, n_c), dtype=bool))
    mask[groups["front_wheel_angle_rate"], :n_c] = np.eye(n_c, dtype=bool)
    for name in ("lateral_deviation_upper", "lateral_deviation_lower", "yaw_rate", "front_slip_angle"):
        mask[groups[name], :n_c] = causal
    for name in ("lateral_deviation_upper", "lateral_deviation_lower", "lateral_deviation_slack"):
        mask[groups[name], n_c] = True
    return mask


def build_condensed_qp(
    bicycle: LinearBicycle,
    config: MpcConfig,
    state: np.ndarray,
    previous_steer_rad: float,
    vx_mps: float,
    preview_distance_m: float,
    demand_radps: np.ndarray,
    first_move_rate_scale: float = 1.0,
    model: DiscreteErrorModel | None = None,
) -> CondensedQp:
    """Build the tick's QP (model update included unless ``model`` is given).

    ``demand_radps`` holds phi_dot_des(k..k+Np-1); ``first_move_rate_scale`` scales the first
    move's rate bound (dt / T when the controller runs faster than the model step).
    """
    n_p, n_c = config.prediction_horizon, config.control_horizon
    if demand_radps.shape != (n_p,):
        raise ValueError(f"demand_radps must have {n_p} values, got shape {demand_radps.shape}")
    if model is None:
        model = build_error_model(bicycle, vx_mps, preview_distance_m, config.sample_time_s)
    response = input_change_response(model, n_p, n_c)
    free = free_response(model, state, previous_steer_rad, demand_radps)
    reference = reference_outputs(bicycle, vx_mps, preview_distance_m, demand_radps)

    # Paper: eps(k) = R - Hx - Pu(k-1) (here also minus the demand's response), N = S^T Q S + R
    # + Lambda^T R_u Lambda, M = 2 S^T Q eps - 2 Lambda^T R_u Gamma u(k-1).
    weights = config.output_weights
    s_w = response[:, :NUM_WEIGHTED_OUTPUTS, :].reshape(n_p * NUM_WEIGHTED_OUTPUTS, n_c)
    error = (reference - free[:, :NUM_WEIGHTED_OUTPUTS]).reshape(-1)
    q_diag = np.tile(weights, n_p)
    qs = q_diag[:, None] * s_w
    lower_ones = np.tril(np.ones((n_c, n_c)))
    hessian = s_w.T @ qs + config.weight_input_change * np.eye(n_c)
    hessian += config.weight_input * (lower_ones.T @ lower_ones)
    gradient = 2.0 * (qs.T @ error) - 2.0 * config.weight_input * previous_steer_rad * lower_ones.sum(axis=0)
    constant = float(error @ (q_diag * error)) + config.weight_input * n_c * previous_steer_rad**2

    groups = constraint_layout(n_p, n_c)
    rows = groups["front_slip_angle"].stop
    a = np.zeros((rows, n_c + 1))
    lo = np.full(rows, -np.inf)
    hi = np.full(rows, np.inf)

    g = groups["front_wheel_angle"]
    a[g, :n_c] = lower_ones
    angle_max = config.max_front_wheel_angle_rad
    rate = np.full(n_c, config.max_front_wheel_angle_change_rad)
    rate[0] *= min(max(first_move_rate_scale, 0.0), 1.0)
    # After a reset outside the bound, allow the fastest return instead of an infeasible problem.
    angle_bound = np.maximum(angle_max, abs(previous_steer_rad) - np.cumsum(rate))
    lo[g] = -angle_bound - previous_steer_rad
    hi[g] = angle_bound - previous_steer_rad

    g = groups["front_wheel_angle_rate"]
    a[g, :n_c] = np.eye(n_c)
    lo[g], hi[g] = -rate, rate

    dy_max = config.max_lateral_deviation_m
    g = groups["lateral_deviation_upper"]
    a[g, :n_c] = response[:, _DY, :]
    a[g, n_c] = -1.0
    hi[g] = dy_max - free[:, _DY]
    g = groups["lateral_deviation_lower"]
    a[g, :n_c] = response[:, _DY, :]
    a[g, n_c] = 1.0
    lo[g] = -dy_max - free[:, _DY]
    g = groups["lateral_deviation_slack"]
    a[g, n_c] = 1.0
    lo[g] = 0.0

    yaw_max = config.yaw_rate_limit_radps(vx_mps)
    g = groups["yaw_rate"]
    a[g, :n_c] = response[:, _YAW, :]
    lo[g], hi[g] = -yaw_max - free[:, _YAW], yaw_max - free[:, _YAW]

    slip_max = config.max_front_slip_angle_rad
    g = groups["front_slip_angle"]
    a[g, :n_c] = response[:, _SLIP, :]
    lo[g], hi[g] = -slip_max - free[:, _SLIP], slip_max - free[:, _SLIP]

    return CondensedQp(
        hessian, gradient, constant, config.slack_weight, config.slack_linear_weight,
        a, lo, hi, groups, float(previous_steer_rad), free, response, reference,
    )


def unconstrained_input_changes(hessian_n: np.ndarray, gradient_m: np.ndarray) -> np.ndarray:
    """The paper's unconstrained optimum dU = 1/2 N^-1 M (section 4.2, last equation)."""
    return 0.5 * np.linalg.solve(hessian_n, gradient_m)


def active_constraint_names(
    qp: CondensedQp, input_changes: np.ndarray, slack: float, relative_tolerance: float = 1.0e-4
) -> tuple[str, ...]:
    """Constraint groups with a row at its bound (within ``relative_tolerance`` of the bound's
    magnitude) on the given solution; ``lateral_deviation_slack`` when the slack is positive."""
    z = np.append(np.asarray(input_changes, dtype=float), slack)
    values = qp.constraint_matrix @ z
    names = []
    for name, rows in qp.groups.items():
        if name == "lateral_deviation_slack":
            continue
        lo, hi, v = qp.lower[rows], qp.upper[rows], values[rows]
        scale = np.maximum.reduce([np.abs(np.where(np.isfinite(lo), lo, 0.0)),
                                   np.abs(np.where(np.isfinite(hi), hi, 0.0)),
                                   np.full(v.shape, 1.0e-3)])
        tol = relative_tolerance * scale
        if np.any((v <= lo + tol) | (v >= hi - tol)):
            base = "lateral_deviation" if name.startswith("lateral_deviation") else name
            if base not in names:
                names.append(base)
    if slack > 1.0e-6:
        names.append("lateral_deviation_slack")
    return tuple(names)


# -- OSQP ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QpSolution:
    """One OSQP solve's outcome."""

    status: str
    accepted: bool
    input_changes: np.ndarray
    slack: float
    iterations: int
    objective: float
    primal: np.ndarray
    dual: np.ndarray


class OsqpCondensedSolver:
    """OSQP set up once for the fixed sparsity of the MPC's QP; each solve updates values only."""

    def __init__(self, config: MpcConfig) -> None:
        self.config = config
        n_p, n_c = config.prediction_horizon, config.control_horizon
        self._n = n_c + 1
        self._a_mask = constraint_sparsity(n_p, n_c)
        self._p_mask = np.triu(np.ones((self._n, self._n), dtype=bool))
        self._p_mask[:n_c, n_c] = False  # dU and eps are not coupled in the cost
        # Column-major positions of the non-zeros = CSC data order.
        self._a_index = np.flatnonzero(self._a_mask.T)
        self._p_index = np.flatnonzero(self._p_mask.T)
        self._solver: osqp.OSQP | None = None
        self._last_primal: np.ndarray | None = None
        self._last_dual: np.ndarray | None = None

    @staticmethod
    def _csc(mask: np.ndarray, values: np.ndarray) -> sparse.csc_matrix:
        """CSC matrix with the given structural pattern (explicit zeros kept)."""
        rows, cols = mask.shape
        indptr = np.concatenate(([0], np.cumsum(mask.sum(axis=0))))
        indices = np.nonzero(mask.T)[1]
        return sparse.csc_matrix((values, indices, indptr), shape=(rows, cols))

    def _p_values(self, qp: CondensedQp) -> np.ndarray:
        n_c = self._n - 1
        p = np.zeros((self._n, self._n))
        p[:n_c, :n_c] = 2.0 * qp.hessian_n
        p[n_c, n_c] = 2.0 * qp.slack_quadratic_weight
        return p.ravel(order="F")[self._p_index]

    def forget_warm_start(self) -> None:
        """Start the next solve cold (after a reset)."""
        self._last_primal = None
        self._last_dual = None

    def solve(self, qp: CondensedQp, allow_slack: bool = True) -> QpSolution:
        """Solve the QP; with ``allow_slack=False`` the slack is fixed at 0 (the hard problem)."""
        n_c = self._n - 1
        q = np.append(-qp.gradient_m, qp.slack_linear_weight)
        p_x = self._p_values(qp)
        a_x = qp.constraint_matrix.ravel(order="F")[self._a_index]
        lower = qp.lower
        upper = qp.upper
        if not allow_slack:
            upper = upper.copy()
            upper[qp.groups["lateral_deviation_slack"]] = 0.0
        if self._solver is None:
            cfg = self.config
            settings = {
                "verbose": False, "eps_abs": cfg.solver_eps_abs, "eps_rel": cfg.solver_eps_rel,
                "max_iter": cfg.solver_max_iterations, "polishing": True, "warm_starting": True,
            }
            if cfg.solver_time_limit_s > 0.0:  # OSQP's own default (1e10 s) means no limit
                settings["time_limit"] = cfg.solver_time_limit_s
            self._solver = osqp.OSQP()
            self._solver.setup(
                self._csc(self._p_mask, p_x), q, self._csc(self._a_mask, a_x), lower, upper, **settings
            )
        else:
            self._solver.update(q=q, l=lower, u=upper, Px=p_x, Ax=a_x)
        if self._last_primal is not None:
            self._solver.warm_start(x=self._last_primal, y=self._last_dual)
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        primal = np.array(result.x, dtype=float)
        dual = np.array(result.y, dtype=float)
        accepted = status in ACCEPTED_STATUSES and bool(np.all(np.isfinite(primal)))
        if accepted:
            # Next tick starts from this solution, shifted by one move (the receding horizon).
            shifted = primal.copy()
            shifted[: n_c - 1] = primal[1:n_c]
            shifted[n_c - 1] = 0.0
            self._last_primal, self._last_dual = shifted, dual
            du, slack = primal[:n_c], max(float(primal[n_c]), 0.0)
            objective = qp.objective(du, slack)
        else:
            du, slack, objective = np.zeros(n_c), 0.0, math.nan
        return QpSolution(status, accepted, du, slack, int(result.info.iter), objective, primal, dual)


# -- the controller -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """The last good solution: absolute wheel angles u(k..k+Nc-1) planned at ``stamp_s``."""

    stamp_s: float
    steering_rad: np.ndarray


class MpcTracker:
    """The paper's MPC tracking controller (section 4.2); implements
    :class:`fdwev_control.tracking.PathTracker`."""

    name = "mpc"

    def __init__(self, vehicle: VehicleParams, config: MpcConfig | None = None) -> None:
        self.config = config or MpcConfig()
        self.vehicle = vehicle
        self.bicycle = LinearBicycle.from_vehicle(vehicle)
        mechanical = vehicle.steering_actuator.angle_limit_rad
        if self.config.max_front_wheel_angle_rad > mechanical:
            raise ValueError(
                f"MpcConfig.max_front_wheel_angle_rad ({self.config.max_front_wheel_angle_rad:.4f} rad) "
                f"exceeds the steering actuator's angle_limit_rad ({mechanical:.4f} rad)"
            )
        self._solver = OsqpCondensedSolver(self.config)
        #: The last tick's QP and solution (for inspection and tests).
        self.last_qp: CondensedQp | None = None
        self.last_solution: QpSolution | None = None
        self._steer_rad = 0.0
        self._last_stamp_s: float | None = None
        self._plan: _Plan | None = None

    def reset(self, front_wheel_angle_rad: float) -> None:
        """Forget the plan and the warm start; continue from this angle (bumpless switch)."""
        if not math.isfinite(front_wheel_angle_rad):
            raise ValueError(f"reset: front_wheel_angle_rad must be finite, got {front_wheel_angle_rad}")
        self._steer_rad = float(front_wheel_angle_rad)
        self._last_stamp_s = None
        self._plan = None
        self._solver.forget_warm_start()
        self.last_qp = None
        self.last_solution = None

    # -- helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _invalid_field(inp: TrackingInput) -> str | None:
        p = inp.preview
        fields = {
            "stamp_s": inp.stamp_s, "vx_mps": inp.vx_mps, "vy_mps": inp.vy_mps,
            "yaw_rate_radps": inp.yaw_rate_radps,
            "preview.lateral_deviation_m": p.lateral_deviation_m,
            "preview.heading_error_rad": p.heading_error_rad,
            "preview.arc_length_m": p.arc_length_m,
            "preview.preview_distance_m": p.preview_distance_m,
        }
        for name, value in fields.items():
            if not math.isfinite(value):
                return f"{name}={value}"
        if p.preview_distance_m < 0.0:
            return f"preview.preview_distance_m={p.preview_distance_m} (must be >= 0)"
        return None

    def _rate_scale(self, stamp_s: float) -> float:
        if self._last_stamp_s is None:
            return 1.0
        dt = stamp_s - self._last_stamp_s
        if dt <= 0.0:
            raise ValueError(
                f"MpcTracker.step: stamp_s {stamp_s} is not after the previous {self._last_stamp_s}; "
                "call reset() after a time jump"
            )
        return min(dt / self.config.sample_time_s, 1.0)

    def _clip_to_input_limits(self, angle_rad: float, rate_scale: float) -> tuple[float, tuple[str, ...]]:
        """Clip a command to the real-time rate bound, then to the wheel-angle bound; names the
        limits that changed it (the QP's own solution only needs this at solver tolerance)."""
        cfg = self.config
        step = cfg.max_front_wheel_angle_change_rad * rate_scale
        names: list[str] = []
        clipped = min(max(angle_rad, self._steer_rad - step), self._steer_rad + step)
        if abs(clipped - angle_rad) > _CLIP_REPORT_RAD:
            names.append("front_wheel_angle_rate")
        # Outside the bound (after a reset) the fastest return is allowed, as in the QP.
        bound = max(cfg.max_front_wheel_angle_rad, abs(self._steer_rad) - step)
        limited = min(max(clipped, -bound), bound)
        if abs(limited - clipped) > _CLIP_REPORT_RAD:
            names.append("front_wheel_angle")
        return limited, tuple(names)

    def _fallback(self, inp: TrackingInput, status: str, rate_scale: float, vx: float) -> TrackingOutput:
        """The last good plan shifted to this instant (its last angle past the end), clipped."""
        if self._plan is not None and math.isfinite(inp.stamp_s):
            elapsed = inp.stamp_s - self._plan.stamp_s
            index = math.floor(elapsed / self.config.sample_time_s + 1.0e-9)
            planned = float(self._plan.steering_rad[min(max(index, 0), self._plan.steering_rad.size - 1)])
        else:
            planned = self._steer_rad
        angle, clipped = self._clip_to_input_limits(planned, rate_scale)
        self._steer_rad = angle
        return TrackingOutput(
            front_wheel_angle_rad=angle,
            curvature_1pm=angle / self.bicycle.curvature_to_front_angle_gain(vx),
            solver_status=status,
            iterations=0 if self.last_solution is None else self.last_solution.iterations,
            fallback_used=True,
            active_constraints=clipped,
            cost=0.0,
        )

    # -- the tick ----------------------------------------------------------------------------------------
    def step(self, inp: TrackingInput) -> TrackingOutput:
        """One MPC tick: rebuild the model at V_x, update the QP, solve, apply the first move."""
        invalid = self._invalid_field(inp)
        vx = inp.vx_mps if math.isfinite(inp.vx_mps) else 0.0
        if invalid is not None:
            # Bad data (e.g. NaN from a sensor): no solve; the shifted plan, clipped, and no clock
            # advance. Without a usable stamp the angle is held.
            self.last_qp, self.last_solution = None, None
            usable_stamp = math.isfinite(inp.stamp_s) and (
                self._last_stamp_s is None or inp.stamp_s > self._last_stamp_s
            )
            scale = self._rate_scale(inp.stamp_s) if usable_stamp else 0.0
            return self._fallback(inp, f"invalid input: {invalid}", scale, vx)
        rate_scale = self._rate_scale(inp.stamp_s)
        self._last_stamp_s = inp.stamp_s
        cfg = self.config
        p = inp.preview
        # Paper signs: dy = -lateral_deviation_m, dphi = -heading_error_rad (lateral_model docstring).
        state = np.array([-p.lateral_deviation_m, inp.vy_mps, -p.heading_error_rad, inp.yaw_rate_radps])
        demand = preview_yaw_rate_demand(
            inp.path, p.arc_length_m, vx, cfg.sample_time_s, cfg.prediction_horizon
        )
        qp = build_condensed_qp(
            self.bicycle, cfg, state, self._steer_rad, vx, p.preview_distance_m, demand, rate_scale
        )
        solution = self._solver.solve(qp)
        self.last_qp, self.last_solution = qp, solution
        if not solution.accepted:
            return self._fallback(inp, solution.status, rate_scale, vx)
        sequence = qp.steering_sequence(solution.input_changes)
        angle, clipped = self._clip_to_input_limits(float(sequence[0]), rate_scale)
        self._plan = _Plan(inp.stamp_s, sequence)
        self._steer_rad = angle
        active = active_constraint_names(qp, solution.input_changes, solution.slack)
        active += tuple(name for name in clipped if name not in active)
        return TrackingOutput(
            front_wheel_angle_rad=angle,
            curvature_1pm=angle / self.bicycle.curvature_to_front_angle_gain(vx),
            solver_status=solution.status,
            iterations=solution.iterations,
            fallback_used=False,
            active_constraints=active,
            cost=solution.objective,
        )

