"""Chassis allocation node: SteeringCommand -> WheelCommand (four angles, four torques).

Subscribes ``control/steering_cmd`` (fdwev_msgs/SteeringCommand), ``vehicle/odom``
(nav_msgs/Odometry, twist in base_link) and ``vehicle/wheel_states`` (fdwev_msgs/WheelStates);
publishes ``chassis/wheel_cmd`` (fdwev_msgs/WheelCommand), ``chassis/steering_mode``
(fdwev_msgs/SteeringMode, latched) and ``/diagnostics``.

Steering mode: the chassis' parameters ``steering_mode`` and ``four_wheel_ratio_min/max`` are
the graph's one source of the mode. The chassis publishes them latched at start and on every
change (stamped with the newest odometry it holds, so a bag records when); the tracker models
the mode it names and names it in its commands. A mode change mid-run is bumpless: commands of
the previous mode still in flight are followed during the handover
(:meth:`fdwev_control.allocation.ChassisAllocator.set_config`); a command of another mode is
refused with the reason.

Lockstep (docs/ARCHITECTURE.md, step 4): each SteeringCommand is answered by one WheelCommand of
the same stamp, computed by :class:`fdwev_control.allocation.ChassisAllocator` from the odometry
and wheel states of that stamp (whichever of the three arrives last triggers it). All three are
subscribed raw and decoded here (:mod:`fdwev_node.cdr`, :mod:`fdwev_node.odometry`); bytes that
are no such message are dropped and counted (``rejected_commands``, ``rejected_odometry``,
``rejected_wheel_states``). A repeated
stamp is answered by republishing the last WheelCommand, never by recomputing; an older one is
dropped (one :class:`fdwev_common.lockstep_join.LockstepJoin` over the three inputs).

Bad input: a steering command with a non-finite field (or one for another steering mode) is
rejected and answered at once, and the tracker's refusal of a step (``refusal`` set: its inputs
were valid, but it cannot command from them, e.g. the car too far off the trajectory) is answered
like a command, once the step's odometry and wheel states are in (also the first step: then the
wheels stay straight), both by the minimum-risk stop of
:meth:`fdwev_control.allocation.ChassisAllocator.fallback` (steering held, braking at a share of
mu g to a standstill, brakes holding). Stale steering (the newest SteeringCommand older than
``steering_timeout_s`` of sim time behind an odometry sample the chassis holds in full, i.e. the
tracker has fallen silent while the sim went on) is answered the same way, stamped with that
odometry sample. Every command that arrives counts as a sign of life, also one for a step the
watchdog has answered already: the next step waits for the tracker again, whatever order the
messages came in, and its command takes over (within ``recovery_window_s`` while rolling, else
after the standstill). Fallback episodes, their total and longest duration, rejected commands,
stale steps, late commands and the tracker's refusals are counted on ``/diagnostics`` (ERROR
while a fallback answers). No command is published before the tracker's first command or refusal
(start-up).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from fdwev_msgs.msg import SteeringCommand, SteeringMode, WheelStates
from rclpy.node import Node

from fdwev_common import graph_contract as contract
from fdwev_common.lockstep_join import Arrival, LockstepJoin
from fdwev_common.model_mismatch import LoopModel
from fdwev_control.allocation import (
    ChassisAllocator,
    ChassisCommand,
    ChassisConfig,
    ChassisMeasurement,
    ChassisOutput,
    invalid_fields,
)
from fdwev_msgs_py.conversions import (
    ns_to_stamp,
    stamp_to_ns,
    steering_command_rear,
    steering_command_refusal,
    wheel_command_to_msg,
)
from fdwev_node import topics
from fdwev_node.cdr import CdrDecoder, CdrTemplate, decode_or_report
from fdwev_node.diagnostics import diagnostic
from fdwev_node.odometry import OdometrySample, decode_odometry
from fdwev_node.parameters import (
    ParameterSet,
    ParamSpec,
    config_from_values,
    config_specs,
    loop_model_from,
    loop_model_specs,
)
from fdwev_node.reader_gate import START_READER_SPECS, subscribe_once_read
from fdwev_node.runtime import run_node

NODE_NAME = contract.CHASSIS_NODE
#: While a limit keeps binding, the diagnostic is repeated at most this often (sim time) [s].
DIAGNOSTIC_REPEAT_S = 1.0
_NS = 1_000_000_000
_STEERING_COMMAND = CdrDecoder(SteeringCommand)
_WHEEL_STATES = CdrDecoder(WheelStates)
_WHEEL_COMMAND = CdrTemplate(wheel_command_to_msg(np.zeros(4), np.zeros(4), ns_to_stamp(0)),
                             ["header.stamp.sec", "header.stamp.nanosec", "steering_angle_rad", "torque_nm"])


def parameter_specs() -> list[ParamSpec]:
    """The node's parameters: the loop model's sources and overrides, the ChassisConfig tunables."""
    return [*loop_model_specs(), *config_specs(ChassisConfig), *START_READER_SPECS]


def config_from(values: dict[str, Any], model: LoopModel) -> ChassisConfig:
    return config_from_values(ChassisConfig, values, quantities=model.quantities())


class ChassisNode(Node):
    """Thin adapter around :class:`ChassisAllocator` (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._params = ParameterSet(self, parameter_specs(), on_change=self._on_parameters)
        self._model = loop_model_from(self._params.values)
        self._allocator = ChassisAllocator(self._model.vehicle, config_from(self._params.values, self._model))
        self._wheel_pub = topics.publisher(self, contract.WHEEL_CMD)
        self._mode_pub = topics.publisher(self, contract.STEERING_MODE)
        self._diag_pub = topics.publisher(self, contract.DIAGNOSTICS)
        # Raw: the per-step inputs are decoded here (fdwev_node.cdr), not converted by rclpy.
        topics.subscription(self, contract.STEERING_CMD, self._on_steering, raw=True)
        subscribe_once_read(self, NODE_NAME, lambda: topics.subscription(
            self, contract.ODOM, self._on_odometry, raw=True))
        topics.subscription(self, contract.WHEEL_STATES, self._on_wheel_states, raw=True)

        #: Samples: (ChassisCommand, refusal) of a steering command, OdometrySample, WheelStates.
        self._join: LockstepJoin[bytes] = LockstepJoin(("steering", "odometry", "wheel_states"))
        self._newest_steering_ns: int | None = None
        self._started = False
        self._answered_by_watchdog = False
        self._late_commands = 0
        self._rejected_commands = 0
        self._stale_steps = 0
        self._rejected_odometry = 0  # undecodable odometry messages (a foreign publisher's)
        self._rejected_wheel_states = 0  # undecodable wheel states (a foreign publisher's)
        self._tracker_refusals = 0  # steps the tracker refused to command, answered by the fallback
        self._fallback_steps = 0
        self._diag_counts: tuple[int, ...] = ()
        self._diag_limits: tuple[str, ...] = ()
        self._diag_stamp_ns: int | None = None
        self._newest_odometry_ns = 0
        self._publish_steering_mode()

    # -- parameters -------------------------------------------------------------------------------
    def _on_parameters(self, changes: dict[str, Any]) -> str | None:
        try:
            config = config_from({**self._params.values, **changes}, self._model)
        except ValueError as exc:
            return str(exc)
        previous = self._allocator.config
        self._allocator.set_config(config)
        if _mode_fields(config) != _mode_fields(previous):
            self.get_logger().info(
                f"steering mode {previous.steering_mode} -> {config.steering_mode} at "
                f"{self._newest_odometry_ns / _NS:.3f} s"
            )
            self._publish_steering_mode()
        return None

    def _publish_steering_mode(self) -> None:
        msg = SteeringMode()
        msg.header.stamp = ns_to_stamp(self._newest_odometry_ns)
        msg.header.frame_id = "base_link"
        config = self._allocator.config
        msg.steering_mode, msg.four_wheel_ratio_min, msg.four_wheel_ratio_max = _mode_fields(config)
        self._mode_pub.publish(msg)

    # -- inputs -----------------------------------------------------------------------------------
    def _on_steering(self, data: bytes) -> None:
        msg, _ = decode_or_report(self, _STEERING_COMMAND.decode, data, "steering command")
        if msg is None:
            self._rejected_commands += 1  # dropped unanswered: it names no step
            return
        stamp = stamp_to_ns(msg.header.stamp)
        refusal = steering_command_refusal(msg)
        command = _command_from(msg)
        bad = [] if refusal else invalid_fields(command)
        if not bad and (self._newest_steering_ns is None or stamp > self._newest_steering_ns):
            # A sign of life even when its step was answered already (the watchdog must release),
            # also a refusal: the tracker answers, so the refusal (not the watchdog) answers its step.
            self._newest_steering_ns = stamp
        arrival = self._join.arrival(stamp)
        if arrival is Arrival.REPEATED:
            self._wheel_pub.publish(self._join.reply)
            if self._answered_by_watchdog:
                self._late_commands += 1
            return
        if arrival is Arrival.STALE:
            self._late_commands += 1
            self.get_logger().warning(
                f"steering command of {stamp / _NS:.3f} s arrived after "
                f"{self._join.answered_ns / _NS:.3f} s was answered; ignored",
                throttle_duration_sec=1.0,
            )
            return
        if bad:
            reason = "non-finite steering command: " + ", ".join(bad)
            self._rejected_commands += 1
            if self._started:
                answer = self._allocator.fallback(command.stamp_s, reason, self._measurement_at(stamp))
                self._publish(stamp, answer)
            else:
                self.get_logger().error(f"{reason} (before the first valid command: not answered)")
            return
        self._join.offer("steering", stamp, (command, refusal))
        self._try_answer(stamp)

    def _measurement_at(self, stamp: int) -> ChassisMeasurement | None:
        j = self._join
        if not (j.holds("odometry", stamp) and j.holds("wheel_states", stamp)):
            return None
        return _measurement_from(j.sample("odometry", stamp), j.sample("wheel_states", stamp))

    def _on_odometry(self, data: bytes) -> None:
        msg, _ = decode_odometry(self, data)
        if msg is None:
            self._rejected_odometry += 1  # dropped: the step's own sample comes with the re-send
            return
        stamp = msg.stamp_ns
        self._newest_odometry_ns = max(self._newest_odometry_ns, stamp)
        arrival = self._join.offer("odometry", stamp, msg)
        if arrival is Arrival.REPEATED and self._answered_by_watchdog:
            # The sim re-sent a step no tracker answers: answer once per re-send.
            self._wheel_pub.publish(self._join.reply)
        if arrival is Arrival.FRESH:
            self._on_sensor_sample(stamp)

    def _on_wheel_states(self, data: bytes) -> None:
        msg, _ = decode_or_report(self, _WHEEL_STATES.decode, data, "wheel states")
        if msg is None:
            self._rejected_wheel_states += 1  # dropped: the step's own sample comes with the re-send
            return
        stamp = stamp_to_ns(msg.header.stamp)
        if self._join.offer("wheel_states", stamp, msg) is Arrival.FRESH:
            self._on_sensor_sample(stamp)

    def _on_sensor_sample(self, stamp: int) -> None:
        self._try_answer(stamp)
        self._check_stale(stamp)

    # -- answering --------------------------------------------------------------------------------
    def _try_answer(self, stamp: int) -> None:
        inputs = self._join.take(stamp)
        if inputs is None:
            return
        measurement = _measurement_from(inputs["odometry"], inputs["wheel_states"])
        command, refusal = inputs["steering"]
        if refusal:
            # With the step's own measurement, as any command: the same answer whatever the order.
            self._tracker_refusals += 1
            reason = f"tracker refuses to command: {refusal}"
            output = self._allocator.fallback(stamp / _NS, reason, measurement)
        else:
            output = self._allocator.step(command, measurement)
        self._started = True
        self._publish(stamp, output)

    def _check_stale(self, stamp: int) -> None:
        """Answer the sim's step itself when the tracker has been silent too long (sim time)."""
        if not self._started or self._newest_steering_ns is None:
            return
        j = self._join
        if j.arrival(stamp) is not Arrival.FRESH or j.holds("steering", stamp):
            return
        if not (j.holds("odometry", stamp) and j.holds("wheel_states", stamp)):
            return
        age_s = (stamp - self._newest_steering_ns) / _NS
        if age_s <= self._allocator.config.steering_timeout_s:
            return
        reason = (
            f"steering command stale: newest {self._newest_steering_ns / _NS:.3f} s is {age_s:.3f} s "
            f"behind odometry {stamp / _NS:.3f} s (steering_timeout_s "
            f"{self._allocator.config.steering_timeout_s})"
        )
        self._stale_steps += 1
        self._publish(stamp, self._allocator.fallback(stamp / _NS, reason, self._measurement_at(stamp)),
                      by_watchdog=True)

    def _publish(self, stamp: int, output: ChassisOutput, by_watchdog: bool = False) -> None:
        sec, nanosec = divmod(stamp, _NS)
        data = _WHEEL_COMMAND.encode(sec, nanosec, *output.steering_angle_rad, *output.torque_nm)
        self._wheel_pub.publish(data)  # CDR bytes: no conversion of a message from Python
        self._join.answer(stamp, data)
        self._answered_by_watchdog = by_watchdog
        if output.fallback_reason:
            self._fallback_steps += 1
            self.get_logger().error(output.fallback_reason, throttle_duration_sec=1.0)
        self._diagnose(stamp, output)

    # -- diagnostics ------------------------------------------------------------------------------
    def _diagnose(self, stamp: int, output: ChassisOutput) -> None:
        """Publish when the set of binding limits changes, and at most once per
        DIAGNOSTIC_REPEAT_S (sim time) while one keeps binding; a clear set publishes one OK."""
        limits = output.active_limits
        previous, self._diag_limits = self._diag_limits, limits
        record = self._allocator.fallback_record()
        counts = (record.episodes, self._rejected_commands, self._late_commands, self._rejected_odometry,
                  self._rejected_wheel_states, self._tracker_refusals)
        counts_changed, self._diag_counts = counts != self._diag_counts, counts
        if counts_changed:
            due = True
        elif limits:
            due = (
                limits != previous
                or self._diag_stamp_ns is None
                or (stamp - self._diag_stamp_ns) / _NS >= DIAGNOSTIC_REPEAT_S
            )
        else:
            due = bool(previous)  # just cleared
        if not due:
            return
        self._diag_stamp_ns = stamp
        if output.fallback_reason:
            level, message = DiagnosticStatus.ERROR, output.fallback_reason
        elif limits:
            level, message = DiagnosticStatus.WARN, "limit binding: " + ", ".join(limits)
        else:
            level, message = DiagnosticStatus.OK, "no limit binding"
        values = {
            "stamp_s": f"{stamp / _NS:.9f}",
            "steering_mode": self._allocator.config.steering_mode,
            "active_limits": ",".join(limits),
            "demanded_force_n": f"{output.demanded_force_n:.1f}",
            "achieved_force_n": f"{output.achieved_force_n:.1f}",
            "yaw_moment_nm": f"{output.yaw_moment_nm:.1f}",
            "rear_ratio": f"{output.rear_ratio:.4f}",
            "speed_error_mps": f"{output.speed_error_mps:.4f}",
            "fallback_steps": str(self._fallback_steps),
            "fallback_episodes": str(record.episodes),
            "fallback_total_s": f"{record.total_s:.3f}",
            "fallback_longest_s": f"{record.longest_s:.3f}",
            "fallback_active": str(record.active).lower(),
            "fallback_deceleration_mps2": f"{self._allocator.fallback_deceleration_mps2:.3f}",
            "rejected_commands": str(self._rejected_commands),
            "stale_steps": str(self._stale_steps),
            "rejected_odometry": str(self._rejected_odometry),
            "rejected_wheel_states": str(self._rejected_wheel_states),
            "tracker_refusals": str(self._tracker_refusals),
            "late_commands": str(self._late_commands),
        }
        self._diag_pub.publish(
            diagnostic(ns_to_stamp(stamp), contract.CHASSIS_STATUS, NODE_NAME, level, message, values)
        )


def _mode_fields(config: ChassisConfig) -> tuple[str, float, float]:
    return config.steering_mode, config.four_wheel_ratio_min, config.four_wheel_ratio_max


def _command_from(msg: Any) -> ChassisCommand:
    """A SteeringCommand's content (a decoded one: fdwev_node.cdr.CdrDecoder's named tuple)."""
    rear_wheel_angle_rad, steering_mode = steering_command_rear(msg)
    return ChassisCommand(
        stamp_s=stamp_to_ns(msg.header.stamp) / _NS,
        front_wheel_angle_rad=msg.front_wheel_angle_rad,
        curvature_1pm=msg.curvature_1pm,
        target_speed_mps=msg.target_speed_mps,
        target_acceleration_mps2=msg.target_acceleration_mps2,
        rear_wheel_angle_rad=rear_wheel_angle_rad,
        steering_mode=steering_mode,
    )


def _measurement_from(odometry: OdometrySample, wheels: Any) -> ChassisMeasurement:
    """``wheels``: a decoded WheelStates (fdwev_node.cdr.CdrDecoder's named tuple: its float64[4]
    fields are tuples of four floats already)."""
    return ChassisMeasurement(
        speed_mps=odometry.vx_mps,
        yaw_rate_radps=odometry.yaw_rate_radps,
        normal_load_n=wheels.normal_load_n,
        lateral_force_n=wheels.lateral_force_n,
        angular_speed_radps=wheels.angular_speed_radps,
    )


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(ChassisNode, args, label="fdwev_chassis"))


if __name__ == "__main__":
    main()
