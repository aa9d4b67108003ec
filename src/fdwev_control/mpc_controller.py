"""MPC path-tracking controller (paper, section 4.2) on OSQP: the tracker-facing part.

The paper's linear 2-DOF lateral error model (section 2, via
:class:`fdwev_common.lateral_model.LinearBicycle`) is rebuilt each tick for the current V_x and
preview distance L_eff and discretised exactly (zero-order hold) at T = 0.05 s
(:mod:`fdwev_control.mpc_model`); the condensed QP in the input changes dU plus one slack is
solved by OSQP, set up once and updated in place (:mod:`fdwev_control.mpc_qp`). This module turns
a :class:`~fdwev_control.tracking.TrackingInput` into that QP and the solution into a command.

Decisions the paper leaves open:

State and signs
    ``x = [dy, y_dot, dphi, phi_dot] = [-lateral_deviation_m, v_y, -heading_error_rad, r]``
    (path_geometry reports the vehicle relative to the path; the paper the path relative to the
    vehicle). ``L_eff`` is the PreviewState's ``preview_distance_m``.
Output references
    The outputs of exact steady tracking (:func:`fdwev_control.mpc_model.reference_outputs`):
    dy 0; dphi the body side-slip angle cornering needs; phi_dot the demanded yaw rate;
    y_L2slipcomp ``L_eff^2 phi_dot_des / (2 V_x)``, the path's own bend over L_eff, so that what
    is penalised is ``dy + L_eff (dphi - beta delta_f)``. (A zero reference there would pull the
    car inside every bend by about L_eff^2 kappa / 2, a zero dphi reference would fight the body
    slip the car needs.)
Yaw-rate demand
    ``phi_dot_des(k+m) = kappa(s_m) v_m`` along the predicted arc length from the vehicle's
    projection, with the planned speed profile's shape anchored at the actual speed
    (:func:`fdwev_control.mpc_model.preview_yaw_rate_demand`); straight beyond the path's end.
The soft lateral-deviation bound
    "Output deviation within [-0.5, 0.5] m" bounds the predicted current lateral deviation dy
    (the quantity the paper reports as lateral deviation) at every prediction step i = 1..Np:
    ``|dy(k+i)| <= 0.5 + eps``, eps >= 0 one slack for the horizon, costing ``1000 eps^2``. Each
    tick solves the hard problem first (eps pinned to 0) and, only when OSQP reports it primal
    infeasible, the same QP with eps free: the slack engages exactly when the hard problem is
    infeasible. (The hard solve is skipped when a cheap sufficient test already proves it
    infeasible: some predicted |dy| beyond the bound even with every move at its rate bound.)
    With eps always free a quadratic penalty would engage on every active bound, and an exact
    linear penalty large enough to prevent that makes OSQP converge much more slowly.
    The yaw-rate bound ``|phi_dot| <= 0.85 mu g / V_x`` and the front slip-angle bound
    ``|alpha_f| <= 2.5 deg`` are hard on i = 1..Np; the wheel angle (+-20 deg) and its change
    (+-0.47 deg per T) are hard on the Nc moves.
Control period versus model step
    The tracker calls :meth:`MpcTracker.step` on every odometry sample (0.02 s by default); the
    model step stays T = 0.05 s. Each call solves afresh from the current state and moves the
    command along the first move's ramp: ``delta = u(k-1) + min(dt/T, 1) dU_0``, dt from the
    stamps. So the per-T rate bound holds in real time at any control period, and the QP's
    first move is not squeezed into a fraction of a step (which would keep the rate bound active
    on almost every tick). The first call after :meth:`MpcTracker.reset` keeps the reset angle
    (dt unknown; bumpless) and forms the plan.
Delay compensation (not in the paper; off in a config built in code)
    The paper's co-simulation had no delay to compensate; the graph has two: the odometry
    describes the state ``sensing_delay_s`` ago (``sensing.delay_s`` of the vehicle file, 0.065 s)
    and a command reaches the wheels about ``actuator_delay_s`` later (the steering lag,
    ``steering_actuator.time_constant_s``, 0.05 s); the tracker node fills both from the vehicle
    file (0 in a config built in code). With either
    set, the measured error state is first predicted over their sum with the model and the
    commands already sent (:func:`fdwev_control.mpc_model.predict_state_over_delay`), and the
    QP and the yaw-rate preview start from that state and arc length. Without it the MPC, which
    is steering-rate bound through the park's S-bend, began unwinding the second bend late and
    overshot (the deviations with and without: docs/PAPER_MAP.md, deviation 17; with it:
    ``docs/RESULTS.md``).
Fallback
    On primal infeasibility of the soft problem, dual infeasibility, maximum iterations, time
    limit, a non-finite solution or a non-finite input, the command follows the last good plan's
    ramp shifted to this instant (its last angle past the end), clipped to the angle and the
    real-time rate bounds; without a plan the angle is held. ``fallback_used`` and
    ``solver_status`` say so. A state that already violates a hard output bound (a yaw rate above
    the bound, say) keeps the problem infeasible until the state recovers; the command then
    follows and finally holds the last plan.
Rear steering
    ``rear_steering = "scheduled"`` (default) follows the steering mode of :meth:`MpcTracker.set_steering`:
    the prediction model has delta_r = q(V_x) delta_f (0 in front mode) and the command's rear
    angle is q delta_f. ``"free"`` (needs the chassis in ``four_wheel`` mode) makes delta_r a
    second decision variable of the same QP (one controller, one registry entry: the two differ
    only in the model's input columns and a few constraint rows), with its own angle and rate
    bounds, R weight, rear slip-angle bound and a Q weight on the body side-slip (reference 0, so
    the heading reference of exact tracking is 0 too); its command follows the rear plan's ramp
    like the front one. A reset keeps the rear angle (the tracker node resets with the front only).
Determinism
    ``solver_time_limit_s = 0`` (default) disables OSQP's wall-clock limit so the result never
    depends on the machine's load; ``solver_max_iterations`` bounds the work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fdwev_common.lateral_model import FRONT_STEERING, AxleSteering, LinearBicycle
from fdwev_common.vehicle_params import VehicleParams
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_model import predict_state_over_delay, preview_yaw_rate_demand
from fdwev_control.mpc_qp import CondensedQp, CondensedQpBuilder, OsqpCondensedSolver, QpSolution
from fdwev_control.tracking import TrackingInput, TrackingOutput

__all__ = ["MpcConfig", "MpcTracker"]

#: A safety clip of the command larger than this is reported in ``active_constraints`` [rad].
_CLIP_REPORT_RAD = 1.0e-7


# -- the controller -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Plan:
    """The last good solution as a ramp: wheel angle ``angles_rad[j]`` at ``stamp_s + j T``
    (j = 0 is u(k-1) at the solve, then u(k..k+Nc-1)); held after the last knot."""

    stamp_s: float
    angles_rad: np.ndarray
    #: Free rear steering: the rear angles at the same knots.
    rear_angles_rad: np.ndarray | None = None

    def angle_at(self, time_s: float, sample_time_s: float) -> float:
        knots = self.stamp_s + sample_time_s * np.arange(self.angles_rad.size)
        return float(np.interp(time_s, knots, self.angles_rad))

    def rear_angle_at(self, time_s: float, sample_time_s: float) -> float:
        assert self.rear_angles_rad is not None
        knots = self.stamp_s + sample_time_s * np.arange(self.rear_angles_rad.size)
        return float(np.interp(time_s, knots, self.rear_angles_rad))


def _rate_and_angle_clip(target: float, current: float, step: float, max_angle: float) -> tuple[float, float]:
    """``target`` within ``current +- step`` (rate), then within the angle bound (outside it,
    after a reset, the fastest return is allowed, as in the QP): (rate-clipped, final)."""
    clipped = min(max(target, current - step), current + step)
    bound = max(max_angle, abs(current) - step)
    return clipped, min(max(clipped, -bound), bound)


class MpcTracker:
    """The paper's MPC tracking controller (section 4.2); implements
    :class:`fdwev_control.tracking.PathTracker`.

    Each call solves the QP from the current state and moves the command along the first move's
    ramp: ``delta = u(k-1) + min(dt / T, 1) * dU_0`` with dt the time since the previous call
    (from the stamps), i.e. the command for the coming period is where the plan's ramp from
    u(k-1) to u(k) = u(k-1) + dU_0 over T stands after dt. The rate bound of dU_0 (0.47 deg per
    T) therefore holds in real time at any control period, and the QP's model step stays T. On
    the first call after :meth:`reset` dt is unknown: the command stays at the reset angle
    (bumpless) while the plan is formed.
    """

    name = "mpc"

    def __init__(self, vehicle: VehicleParams, config: MpcConfig | None = None) -> None:
        self.config = config or MpcConfig()
        self.vehicle = vehicle
        self.bicycle = LinearBicycle.from_vehicle(vehicle)
        self._free_rear = self.config.rear_steering == "free"
        self.steering = AxleSteering("four_wheel") if self._free_rear else FRONT_STEERING
        if problem := self.config.vehicle_problem(vehicle):
            raise ValueError(problem)
        self._builder = CondensedQpBuilder(self.bicycle, self.config)
        self._solver = OsqpCondensedSolver(self.config)
        #: The last tick's QP and solution (None when the tick did not solve), for inspection.
        self.last_qp: CondensedQp | None = None
        self.last_solution: QpSolution | None = None
        #: The last solved tick's initial error state and arc length (after the delay prediction).
        self.last_initial_state: np.ndarray | None = None
        self.last_initial_arc_length_m: float | None = None
        self._steer_rad = 0.0
        self._rear_rad = 0.0
        self._last_stamp_s: float | None = None
        self._plan: _Plan | None = None
        #: Commands sent, as (stamp, angle, rear angle) from that stamp on, while delay
        #: compensation needs them.
        self._sent: list[tuple[float, float, float]] = []

    def set_steering(self, steering: AxleSteering) -> None:
        """Model the chassis' steering mode from the next tick on (plan and state kept: bumpless)."""
        problem = self.config.steering_problem(steering.mode)
        if problem:
            raise ValueError(problem)
        self.steering = steering

    def _rear_ratio(self, vx_mps: float) -> float:
        """The scheduled delta_r / delta_f (0 with free rear steering: the rear is its own input)."""
        return 0.0 if self._free_rear else self.steering.rear_ratio(self.bicycle, vx_mps)

    def reset(self, front_wheel_angle_rad: float) -> None:
        """Forget the plan and the warm start; continue from this angle (bumpless switch)."""
        if not math.isfinite(front_wheel_angle_rad):
            raise ValueError(f"reset: front_wheel_angle_rad must be finite, got {front_wheel_angle_rad}")
        self._steer_rad = float(front_wheel_angle_rad)
        self._last_stamp_s = None
        self._plan = None
        self._sent.clear()
        self._solver.forget_warm_start()
        self.last_qp = None
        self.last_solution = None

    # -- helpers -----------------------------------------------------------------------------------
    @staticmethod
    def _invalid_field(inp: TrackingInput) -> str | None:
        p = inp.preview
        fields = (
            ("stamp_s", inp.stamp_s), ("vx_mps", inp.vx_mps), ("vy_mps", inp.vy_mps),
            ("yaw_rate_radps", inp.yaw_rate_radps),
            ("preview.lateral_deviation_m", p.lateral_deviation_m),
            ("preview.heading_error_rad", p.heading_error_rad),
            ("preview.arc_length_m", p.arc_length_m),
            ("preview.preview_distance_m", p.preview_distance_m),
        )
        for name, value in fields:
            if not math.isfinite(value):
                return f"{name}={value}"
        if p.preview_distance_m < 0.0:
            return f"preview.preview_distance_m={p.preview_distance_m} (must be >= 0)"
        return None

    def _elapsed_s(self, stamp_s: float) -> float:
        """Time since the previous call; 0 on the first call after a reset."""
        if self._last_stamp_s is None:
            return 0.0
        dt = stamp_s - self._last_stamp_s
        if dt <= 0.0:
            raise ValueError(
                f"MpcTracker.step: stamp_s {stamp_s} is not after the previous {self._last_stamp_s}; "
                "call reset() after a time jump"
            )
        return dt

    def _clip_to_input_limits(self, angle_rad: float, elapsed_s: float) -> tuple[float, tuple[str, ...]]:
        """Clip a command to the real-time rate bound, then to the wheel-angle bound; names the
        limits that changed it by more than solver tolerance."""
        return self._clip_axle(angle_rad, elapsed_s, "front")

    def _clip_axle(self, angle_rad: float, elapsed_s: float, axle: str) -> tuple[float, tuple[str, ...]]:
        cfg = self.config
        fraction = min(elapsed_s / cfg.sample_time_s, 1.0)
        if axle == "front":
            current, max_change, max_angle = (
                self._steer_rad, cfg.max_front_wheel_angle_change_rad, cfg.max_front_wheel_angle_rad
            )
        else:
            current, max_change, max_angle = (
                self._rear_rad, cfg.max_rear_wheel_angle_change_rad, cfg.max_rear_wheel_angle_rad
            )
        clipped, limited = _rate_and_angle_clip(angle_rad, current, max_change * fraction, max_angle)
        names: list[str] = []
        if abs(clipped - angle_rad) > _CLIP_REPORT_RAD:
            names.append(f"{axle}_wheel_angle_rate")
        if abs(limited - clipped) > _CLIP_REPORT_RAD:
            names.append(f"{axle}_wheel_angle")
        return limited, tuple(names)

    def _output(
        self, angle_rad: float, vx: float, rear_rad: float | None = None, **fields: object
    ) -> TrackingOutput:
        self._steer_rad = angle_rad
        if self._free_rear:
            self._rear_rad = self._rear_rad if rear_rad is None else rear_rad
            # The path curvature of the steady state: it follows delta_f - delta_r.
            curvature = (angle_rad - self._rear_rad) / self.bicycle.curvature_to_front_angle_gain(vx)
            rear = self._rear_rad
        else:
            rear_ratio = self._rear_ratio(vx)
            curvature = angle_rad / self.bicycle.curvature_to_front_angle_gain(vx, rear_ratio)
            rear = rear_ratio * angle_rad
        return TrackingOutput(
            front_wheel_angle_rad=angle_rad, curvature_1pm=curvature, rear_wheel_angle_rad=rear,
            **fields,  # type: ignore[arg-type]
        )

    def _fallback(self, stamp_s: float, elapsed_s: float, status: str, vx: float,
                  iterations: int) -> TrackingOutput:
        """The last good plan's ramp where it stands at the end of this period (its last angle
        past the end), clipped to the limits; without a plan the angle is held."""
        has_plan = self._plan is not None and math.isfinite(stamp_s)
        if has_plan:
            planned = self._plan.angle_at(stamp_s + elapsed_s, self.config.sample_time_s)
        else:
            planned = self._steer_rad
        angle, clipped = self._clip_to_input_limits(planned, elapsed_s)
        rear = None
        if self._free_rear:
            planned_rear = self._rear_rad
            if has_plan and self._plan.rear_angles_rad is not None:
                planned_rear = self._plan.rear_angle_at(stamp_s + elapsed_s, self.config.sample_time_s)
            rear, rear_clipped = self._clip_axle(planned_rear, elapsed_s, "rear")
            clipped += rear_clipped
        return self._output(
            angle, vx, rear, solver_status=status, iterations=iterations, fallback_used=True,
            active_constraints=clipped, cost=0.0,
        )

    def _record_sent(self, stamp_s: float) -> None:
        """Remember the command just sent while the delay compensation can still need it."""
        horizon = self.config.sensing_delay_s + self.config.actuator_delay_s
        if horizon <= 0.0 or not math.isfinite(stamp_s):
            return
        if self._sent and stamp_s <= self._sent[-1][0]:
            return
        self._sent.append((stamp_s, self._steer_rad, self._rear_rad))
        # Keep the newest command older than the window (it still acts at the window's start).
        while len(self._sent) > 1 and self._sent[1][0] <= stamp_s - horizon:
            self._sent.pop(0)

    def _compensate_delays(self, state: np.ndarray, inp: TrackingInput) -> tuple[np.ndarray, float]:
        """The state when this tick's command reaches the wheels, and the arc length then.

        The measurement describes ``stamp - sensing_delay_s``; a command sent now acts from
        ``stamp + actuator_delay_s`` on. Over that interval the wheels follow the commands
        already sent, delayed by ``actuator_delay_s`` (the last one held); see
        :func:`fdwev_control.mpc_model.predict_state_over_delay`. Before the first command
        after a reset, the reset angle.
        """
        cfg = self.config
        duration = cfg.sensing_delay_s + cfg.actuator_delay_s
        p = inp.preview
        if duration <= 0.0:
            return state, p.arc_length_m
        sent = np.array(self._sent) if self._sent else np.array([(0.0, self._steer_rad, self._rear_rad)])
        stamps, angles = sent[:, 0], sent[:, 1]
        # Relative to the measured state's instant, when each command reaches the wheels.
        change_times = stamps - (inp.stamp_s - cfg.sensing_delay_s) + cfg.actuator_delay_s
        return predict_state_over_delay(
            self.bicycle, state, inp.vx_mps, inp.path, p.arc_length_m, duration, change_times, angles,
            rear_ratio=self._rear_ratio(inp.vx_mps), rear_angles_rad=sent[:, 2] if self._free_rear else None,
        )

    # -- the tick ----------------------------------------------------------------------------------------
    def step(self, inp: TrackingInput) -> TrackingOutput:
        """One MPC tick: predict the state over the delays (if configured), rebuild the model at
        V_x, update the QP, solve, move along dU_0."""
        output = self._tick(inp)
        self._record_sent(inp.stamp_s)
        return output

    def _tick(self, inp: TrackingInput) -> TrackingOutput:
        invalid = self._invalid_field(inp)
        vx = inp.vx_mps if math.isfinite(inp.vx_mps) else 0.0
        if invalid is not None:
            # Bad data (e.g. NaN from a sensor): no solve, no clock advance; the shifted plan,
            # clipped. Without a usable stamp the angle is held.
            self.last_qp, self.last_solution = None, None
            usable = math.isfinite(inp.stamp_s) and (
                self._last_stamp_s is None or inp.stamp_s > self._last_stamp_s
            )
            elapsed = self._elapsed_s(inp.stamp_s) if usable else 0.0
            return self._fallback(inp.stamp_s, elapsed, f"invalid input: {invalid}", vx, 0)
        elapsed = self._elapsed_s(inp.stamp_s)
        self._last_stamp_s = inp.stamp_s
        cfg = self.config
        p = inp.preview
        # Paper signs: dy = -lateral_deviation_m, dphi = -heading_error_rad (lateral_model docstring).
        state = np.array([-p.lateral_deviation_m, inp.vy_mps, -p.heading_error_rad, inp.yaw_rate_radps])
        state, arc_length_m = self._compensate_delays(state, inp)
        self.last_initial_state, self.last_initial_arc_length_m = state, arc_length_m
        demand = preview_yaw_rate_demand(
            inp.path, arc_length_m, vx, cfg.sample_time_s, cfg.prediction_horizon
        )
        qp = self._builder.build(
            state, self._steer_rad, vx, p.preview_distance_m, demand, rear_ratio=self._rear_ratio(vx),
            previous_rear_rad=self._rear_rad,
        )
        solution = self._solver.solve(qp)
        self.last_qp, self.last_solution = qp, solution
        if not solution.accepted:
            return self._fallback(inp.stamp_s, elapsed, solution.status, vx, solution.iterations)
        fraction = min(elapsed / cfg.sample_time_s, 1.0)
        angle, clipped = self._clip_to_input_limits(
            self._steer_rad + fraction * float(solution.input_changes[0]), elapsed
        )
        rear, rear_plan = None, None
        if self._free_rear:
            rear_plan = np.concatenate(([self._rear_rad], qp.rear_sequence(solution.input_changes)))
            rear_change = float(solution.input_changes[cfg.control_horizon])
            rear, rear_clipped = self._clip_axle(self._rear_rad + fraction * rear_change, elapsed, "rear")
            clipped += rear_clipped
        self._plan = _Plan(inp.stamp_s, qp.steering_plan(solution.input_changes), rear_plan)
        active = qp.active_constraints(solution.input_changes, solution.slack)
        active += tuple(name for name in clipped if name not in active)
        return self._output(
            angle, vx, rear, solver_status=solution.status, iterations=solution.iterations,
            fallback_used=False, active_constraints=active, cost=solution.objective,
        )
