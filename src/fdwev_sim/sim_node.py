"""Sim node: the vehicle plant on the ROS graph, and the graph's clock.

Publishes ``/clock`` (rosgraph_msgs/Clock), ``vehicle/odom`` (nav_msgs/Odometry: pose in
``odom``, twist in ``base_link``), TF after REP-105 (tf2_msgs/TFMessage): ``/tf_static`` (latched)
``map -> odom``, the identity (the simulated odometry does not drift, so the odometry pose is the
map pose), and on ``/tf`` at each step ``odom -> base_link`` (the odometry's pose) and
``base_link -> wheel_fl|fr|rl|rr`` (the wheel centres of the vehicle file, turned by the measured
steering angles; the wheel spin is in ``vehicle/wheel_states``; only while /tf has a
subscriber: a viewer, the recorder), ``vehicle/imu`` (sensor_msgs/Imu:
yaw rate, body accelerations incl. gravity on z, as an accelerometer reports them),
``vehicle/wheel_states``
(fdwev_msgs/WheelStates) and ``/diagnostics`` (status ``graph_contract.SIM_RUN_STATUS``, naming
the run by its ``run_id`` parameter).
Subscribes ``chassis/wheel_cmd`` (fdwev_msgs/WheelCommand, raw: decoded by
:class:`fdwev_node.cdr.CdrDecoder`; undecodable bytes are dropped and counted as
``rejected_commands``) and ``planning/active_goal``
(geometry_msgs/PoseStamped, latched: the goal of the planner's current plan): the run ends at that
goal, the scenario's until a goal from outside (``planning/goal``) was planned for; the run status
says which (``goal_source`` scenario|outside, ``goal_x_m``, ``goal_y_m``, ``goal_yaw_rad``).

Modes (``mode`` parameter):

* ``lockstep`` (default): the protocol of ``docs/ARCHITECTURE.md``. The sim publishes the clock
  and the sensors of step k, all stamped t_k, and advances one control period only on the
  WheelCommand stamped t_k. Until it comes the sensors are re-sent every ``resend_period_s``
  (wall clock). A command later than ``command_timeout_s`` (after the first one) is counted as a
  stall and logged, once per ``command_timeout_s``; with ``lockstep_on_timeout`` ``wait`` (the
  default) the sim keeps waiting, so results do not depend on the machine's load or on a slow
  step (a controller built mid-run, a JIT compile); with ``hold`` it counts a timeout and
  advances on the last command, which keeps a graph with a lost node moving but makes the run
  depend on timing. Stepping starts once every node of ``start_nodes`` (in the sim's namespace)
  subscribes to ``vehicle/odom`` and is matched: a name, not a count, so an outside listener
  (``ros2 topic echo vehicle/odom``) neither starts the run early nor holds it back (a listed
  reader that is still unmatched after ``START_MATCH_GRACE_S`` is left out of the wait). The
  node ``start_status_reader`` (the launcher's run watcher) is waited for the same way on
  ``/diagnostics``, so whoever judges the run sees its statuses from the first step on when
  discovery matches it late (within the same grace), and the node ``start_reader`` (the
  recorder, when the launcher records) on every stream topic the sim publishes, for at most
  ``start_reader_wait_s`` (:mod:`fdwev_node.reader_gate`). While a gate waits, the sim warns every
  ``START_WAIT_REPORT_S`` naming the nodes it still misses.
* ``realtime``: one control period per period of wall clock, with the newest valid command;
  a command older than ``command_timeout_s`` counts as a timeout on every step it is held.

Plant (``plant`` parameter): one of :func:`fdwev_sim.plant_registry.plant_registry`: the
built-in ``fdwev`` (the project's plant, default) and ``single_track``, and every
:class:`fdwev_sim.plant_interface.PlantPlugin` another installed package registers as an entry
point of group ``fdwev.plants`` (a plugin that cannot be loaded is logged as an error, naming its
entry point, and left out). A plugin's config fields are declared as ``<name>.<field>``
parameters. The sensing delay, noise, collision checks, run state and diagnostics are the same
for every plant.

This node is the graph's clock (``/clock``): it refuses to start with ``use_sim_time`` true (it
would wait for its own clock forever), e.g. when a params file's ``/**`` section sets it and the
node runs under another name than the section that clears it.

All the physics, the sensing delay, collision checks and the run state are in
:class:`fdwev_sim.runner.SimulationRunner`; this node converts parameters and messages. The sim is
the plant its files describe: the sensing delay is ``sensing.delay_s`` of its ``vehicle_file``, the
adhesion the scenario's (the models of the other nodes read the same quantities,
:mod:`fdwev_common.model_mismatch`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fdwev_msgs.msg import WheelCommand, WheelStates
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from tf2_msgs.msg import TFMessage

from fdwev_common import graph_contract as contract
from fdwev_common.model_mismatch import LoopModel
from fdwev_common.run_outcome import RunState
from fdwev_common.scenario import Pose2D, load_scenario
from fdwev_common.vehicle_params import GRAVITY_MPS2, load_vehicle_params
from fdwev_msgs_py.conversions import WHEEL_STATE_FIELDS, ns_to_stamp, stamp_to_ns, wheel_command_arrays
from fdwev_node import topics
from fdwev_node.cdr import CdrDecoder, CdrTemplate, decode_or_report
from fdwev_node.odometry import quaternion_yaw
from fdwev_node.parameters import ParameterSet, ParamSpec, config_from_values, config_specs
from fdwev_node.reader_gate import (
    START_MATCH_GRACE_S,
    START_READER_SPECS,
    ReaderGate,
    StartReaderWait,
    is_node_name,
)
from fdwev_node.runtime import run_node
from fdwev_sim.plant import PlantConfig
from fdwev_sim.plant_interface import N_WHEELS, PlantPlugin, VehicleSample
from fdwev_sim.plant_registry import BUILTIN_PLANTS, DEFAULT_PLANT, build_plant, plant_registry
from fdwev_sim.runner import NS_PER_S, CommandOutcome, SimConfig, SimulationRunner
from fdwev_sim.sensing import SensorNoiseConfig

NODE_NAME = contract.SIM_NODE
_WHEEL_COMMAND = CdrDecoder(WheelCommand)
_STEERING_ROW = WHEEL_STATE_FIELDS.index("steering_angle_rad")
MODES = ("lockstep", "realtime")
#: What a lockstep sim does when a step's WheelCommand is later than ``command_timeout_s``.
LOCKSTEP_TIMEOUT_ACTIONS = ("wait", "hold")
#: While the start gates wait, the sim names what it misses this often (wall time) [s].
START_WAIT_REPORT_S = 10.0

_LEVELS = {
    RunState.WAITING: DiagnosticStatus.OK,
    RunState.RUNNING: DiagnosticStatus.OK,
    RunState.GOAL_REACHED: DiagnosticStatus.OK,
    RunState.TIMEOUT: DiagnosticStatus.WARN,
    RunState.COLLISION: DiagnosticStatus.ERROR,
}


def parameter_specs(registry: dict[str, PlantPlugin] | None = None) -> list[ParamSpec]:
    """The node's parameters (all fixed for a run: read-only), with ``<name>.<field>`` for every
    plugin plant of ``registry`` (default: the built-in plants)."""
    registry = BUILTIN_PLANTS if registry is None else registry
    specs = [
        ParamSpec("plant", DEFAULT_PLANT, "vehicle model the sim drives (fdwev: the project's "
                  "plant; single_track: nonlinear bicycle model; or an installed plugin)",
                  choices=tuple(registry), read_only=True),
        ParamSpec("scenario", "park", "scenario name (config/scenarios/<name>.yaml) or file path",
                  read_only=True),
        ParamSpec("vehicle_file", "", "vehicle-parameter file (empty: config/vehicle.yaml)", read_only=True),
        ParamSpec("mode", "lockstep", "lockstep: advance on the matching WheelCommand; "
                  "realtime: paced to the wall clock", choices=MODES, read_only=True),
        *config_specs(SimConfig, read_only=True),
        ParamSpec("command_timeout_s", 1.0, "wall-clock wait for the step's WheelCommand after the "
                  "first one before it counts as late (lockstep: a stall; realtime: a timeout)",
                  0.001, 600.0, read_only=True, unit="s"),
        ParamSpec("lockstep_on_timeout", "wait", "lockstep, command late: wait (deterministic) or "
                  "hold the last command and advance (counted as a timeout)",
                  choices=LOCKSTEP_TIMEOUT_ACTIONS, read_only=True),
        ParamSpec("resend_period_s", 0.2, "re-send the step's sensor messages this often (wall clock) "
                  "until its WheelCommand arrives", 0.001, 60.0, read_only=True, unit="s"),
        ParamSpec("start_nodes", [contract.PREVIEW_NODE, contract.TRACKER_NODE, contract.CHASSIS_NODE],
                  "start stepping once these nodes (in the sim's namespace) subscribe to vehicle/odom",
                  read_only=True, check=_start_nodes_problem),
        ParamSpec("start_status_reader", "", "start stepping once this node (in the sim's "
                  "namespace; the launcher's run watcher) also reads /diagnostics ('': none)",
                  read_only=True, check=_start_status_reader_problem),
        *START_READER_SPECS,
        ParamSpec(contract.RUN_ID_KEY, "", "this run's identifier, reported in the /diagnostics run "
                  "status (the launcher gives each run a unique one: its watcher reads no other "
                  "graph's statuses)", read_only=True),
        ParamSpec("diagnostics_period_s", 0.1, "period of the /diagnostics run status (wall clock; "
                  "whoever follows the run sees its progress at this rate)",
                  0.01, 60.0, read_only=True, unit="s"),
        ParamSpec("covariance_floor_std", 1e-3, "standard deviation reported in the covariances where "
                  "no noise is simulated", 1e-9, 10.0, read_only=True),
        ParamSpec("noise_seed", 0, "seed of the measurement noise", 0, 2**31 - 1, read_only=True),
    ]
    specs += config_specs(PlantConfig, read_only=True)  # the built-in plants'
    specs += config_specs(SensorNoiseConfig, "noise", read_only=True)
    for name, plugin in registry.items():
        specs += _plugin_specs(name, plugin)
    return specs


def _start_nodes_problem(value: Any) -> str | None:
    if not value or not all(is_node_name(n) for n in value):
        return f"start_nodes needs at least one node name without a namespace, got {value!r}"
    return None


def _start_status_reader_problem(value: Any) -> str | None:
    if value and not is_node_name(value):
        return f"start_status_reader needs a node name without a namespace ('' for none), got {value!r}"
    return None


def _plugin_specs(name: str, plugin: PlantPlugin) -> list[ParamSpec]:
    if name in BUILTIN_PLANTS or plugin.config_class is None:
        return []
    return config_specs(plugin.config_class, name, read_only=True)


def plant_config_from(
    name: str, plugin: PlantPlugin, values: dict[str, Any], plant_model: LoopModel | None = None
) -> Any:
    """The config of plant ``name`` from the parameter values (built-in: the PlantConfig), its
    model quantities (the adhesion) from ``plant_model``: its vehicle file and the scenario."""
    quantities = None if plant_model is None else plant_model.quantities()
    if name in BUILTIN_PLANTS:
        return config_from_values(PlantConfig, values, quantities=quantities)
    if plugin.config_class is None:
        return None
    return config_from_values(plugin.config_class, values, name, quantities=quantities)


def registered_plants() -> tuple[dict[str, PlantPlugin], list[str]]:
    """The plant registry as this node declares it, and one message per plugin left out (also
    those whose ``<name>.*`` parameters or default config cannot be built)."""
    return plant_registry(_check_default_config)


def _check_default_config(name: str, plugin: PlantPlugin) -> None:
    # Its parameters and its default config must build here, not crash the node later.
    defaults = {spec.name: spec.default for spec in _plugin_specs(name, plugin)}
    plant_config_from(name, plugin, defaults)


def sim_config_from(values: dict[str, Any], plant_model: LoopModel) -> SimConfig:
    """The run's settings; the sensing delay and the adhesion are the plant's own (its vehicle
    file and the scenario)."""
    quantities = plant_model.quantities()
    plant = config_from_values(PlantConfig, values, quantities=quantities)
    noise = dataclasses.replace(
        config_from_values(SensorNoiseConfig, values, "noise"), seed=int(values["noise_seed"])
    )
    config = config_from_values(SimConfig, values, quantities=quantities)
    return dataclasses.replace(config, plant=plant, noise=noise)


def _yaw_quaternion(yaw: float) -> tuple[float, float]:
    """(z, w) of the rotation about z by ``yaw``."""
    return math.sin(0.5 * yaw), math.cos(0.5 * yaw)


class SimNode(Node):
    """Thin adapter around :class:`SimulationRunner` (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter("use_sim_time").value:
            raise ValueError(
                f"node '{self.get_fully_qualified_name()}' has use_sim_time true, but it publishes "
                "/clock itself and would wait for it forever; set use_sim_time:=false for it (a "
                "params file's /** section reaches every node; its own section must carry this "
                "node's name)"
            )
        registry, problems = registered_plants()
        for problem in problems:
            self.get_logger().error(problem)
        self._params = ParameterSet(self, parameter_specs(registry))
        p = self._params
        vehicle = load_vehicle_params(p["vehicle_file"] or None)
        scenario = load_scenario(p["scenario"])
        plant_model = LoopModel(vehicle, scenario.road_adhesion_mu)
        self._plant_name = plant_name = p["plant"]
        plant = build_plant(
            registry, plant_name, vehicle, scenario,
            plant_config_from(plant_name, registry[plant_name], p.values, plant_model),
        )
        self._runner = SimulationRunner(vehicle, scenario, sim_config_from(p.values, plant_model), plant)
        self._mode = p["mode"]
        self._floor_var = float(p["covariance_floor_std"]) ** 2
        self._noise = self._runner.config.noise

        self._clock_pub = topics.publisher(self, contract.CLOCK)
        self._odom_pub = topics.publisher(self, contract.ODOM)
        self._imu_pub = topics.publisher(self, contract.IMU)
        self._wheel_pub = topics.publisher(self, contract.WHEEL_STATES)
        self._diag_pub = topics.publisher(self, contract.DIAGNOSTICS)
        self._tf_pub = topics.publisher(self, contract.TF)
        self._tf_static_pub = topics.publisher(self, contract.TF_STATIC)
        # Raw: decoded here (fdwev_node.cdr), not converted by rclpy.
        topics.subscription(self, contract.WHEEL_CMD, self._on_wheel_command, raw=True)
        topics.subscription(self, contract.ACTIVE_GOAL, self._on_active_goal)
        c = vehicle.chassis
        wheel_z = c.wheel_radius_m - c.cg_height_m  # the wheel centres below the mass centre
        self._wheel_offsets = [(x, y, wheel_z) for x, y in vehicle.wheel_positions_m()]
        self._tf_static_pub.publish(TFMessage(transforms=[
            _transform(ns_to_stamp(0), contract.MAP_FRAME, contract.ODOM_FRAME, (0.0, 0.0, 0.0), 0.0)
        ]))

        self._started = False
        self._start_wait_reported_at = time.monotonic()
        #: Looked at once the other start gates are open.
        self._start_reader = StartReaderWait(self, NODE_NAME, "starting")
        self._start_gates = {
            "start_nodes": ReaderGate(self, [self._odom_pub], p["start_nodes"], START_MATCH_GRACE_S),
            "start_status_reader": ReaderGate(self, [self._diag_pub], [p["start_status_reader"]]
                                              if p["start_status_reader"] else [], START_MATCH_GRACE_S),
            "start_reader": self._start_reader.gate,
        }
        self._got_first_command = False
        self._step_wall = 0.0  # when the current step was first published
        self._publish_wall = 0.0  # when it was last (re-)published
        self._run_wall_start: float | None = None
        self._run_wall_end: float | None = None
        self._run_sim_start = 0.0
        self._last_command_wall = 0.0
        self._reported_state = self._runner.run_state
        self._stalls = 0  # lockstep steps whose command was later than command_timeout_s
        self._stall_reports = 0  # warnings logged for the current step
        self._messages: tuple[bytes, bytes, bytes, bytes, bytes | None] | None = None
        self._templates = self._message_templates()

        check_period = max(0.001, min(p["resend_period_s"], p["command_timeout_s"]) / 4.0)
        self.create_timer(check_period, self._on_check_timer)
        self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics)
        if self._mode == "realtime":
            self.create_timer(self._runner.config.control_period_s, self._on_realtime_tick)
        config = self._runner.config
        self.get_logger().info(
            f"scenario '{scenario.name}' ({scenario.source}), mode {self._mode}, control period "
            f"{config.control_period_s} s, plant '{plant_name}' integrating at "
            f"{1.0 / plant.integration_step_s:g} Hz, sensing delay {self._runner.sensors.delay_s} s; "
            f"waiting for {self._start_gate_description()}"
        )

    @property
    def steps(self) -> int:
        """Control periods advanced so far (the ``steps`` of the run status)."""
        return self._runner.step_index

    def _start_gate_description(self) -> str:
        return "; ".join(filter(None, (gate.description() for gate in self._start_gates.values())))

    # -- stepping ---------------------------------------------------------------------------------
    def _on_check_timer(self) -> None:
        now = time.monotonic()
        if not self._started:
            if self._start_gates_ready(now):
                self._started = True
                self._publish_step(now)
            elif now - self._start_wait_reported_at > START_WAIT_REPORT_S:
                self._start_wait_reported_at = now
                self.get_logger().warning(f"still waiting to start: {self._start_gate_missing()}")
            return
        if self._runner.run_state.finished:
            return
        if self._mode != "lockstep":
            # Realtime: re-send the first sample until the graph answers it (a node that was not
            # matched yet would otherwise never start the loop); afterwards the clock paces.
            if not self._got_first_command and now - self._publish_wall > self._params["resend_period_s"]:
                self._publish_step(now, resend=True)
            return
        timeout = self._params["command_timeout_s"]
        late = now - self._step_wall
        if self._got_first_command and late > timeout and self._params["lockstep_on_timeout"] == "hold":
            self.get_logger().warning(
                f"no WheelCommand for {self._runner.sim_time_s:.3f} s within {timeout} s (wall); "
                "holding the last command"
            )
            self._runner.advance_on_timeout()
            self._after_advance(now)
            return
        if self._got_first_command and late > timeout * (self._stall_reports + 1):
            if self._stall_reports == 0:
                self._stalls += 1
            self._stall_reports += 1
            self.get_logger().warning(
                f"still waiting for the WheelCommand of {self._runner.sim_time_s:.3f} s after "
                f"{late:.1f} s (wall); lockstep does not advance without it"
            )
        if now - self._publish_wall > self._params["resend_period_s"]:
            self._publish_step(now, resend=True)

    def _start_gate_missing(self) -> str:
        """The named readers that no start gate's topic has yet, e.g. ``tracker on /vehicle/odom``."""
        missing = [m for gate in self._start_gates.values() for m in gate.missing()]
        return "; ".join(missing) or "every named reader is there; waiting for discovery to match them"

    def _start_gates_ready(self, now: float) -> bool:
        """Every start gate (``start_nodes`` on odometry, ``start_status_reader`` on
        /diagnostics, ``start_reader`` on every stream topic of the sim) has its named readers,
        and they are matched (module docstring); the start reader's only for
        ``start_reader_wait_s``."""
        gates = self._start_gates
        if not all(gates[name].is_open(now) for name in ("start_nodes", "start_status_reader")):
            return False
        return self._start_reader.passed(now)

    def _on_wheel_command(self, data: bytes) -> None:
        if not self._started or self._runner.run_state.finished:
            return
        msg, reason = decode_or_report(self, _WHEEL_COMMAND.decode, data, "WheelCommand")
        if msg is None:
            self._runner.reject_command(reason)  # dropped: the step's re-send brings its answer again
            return
        steer, torque = wheel_command_arrays(msg)
        now = time.monotonic()
        if self._mode == "realtime":
            reason = self._runner.hold_command(steer, torque)
            if reason is None:
                self._got_first_command = True
                self._last_command_wall = now
            else:
                self._log_rejection(self._runner.sim_time_s, reason)
            return
        stamp = stamp_to_ns(msg.header.stamp)
        outcome = self._runner.offer_command(stamp, steer, torque)
        if outcome is CommandOutcome.STALE:
            if stamp > self._runner.stamp_ns:
                self.get_logger().warning(
                    f"WheelCommand stamped {stamp / NS_PER_S:.3f} s is ahead of the sim "
                    f"({self._runner.sim_time_s:.3f} s); ignored"
                )
            return  # an answer to a re-sent, already advanced step: nothing to do
        if outcome is CommandOutcome.REJECTED:
            self._log_rejection(stamp / NS_PER_S, self._runner.last_rejection or "")
        self._got_first_command = True
        self._after_advance(now)

    def _on_active_goal(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        if msg.header.frame_id != contract.MAP_FRAME or not all(
            math.isfinite(v) for v in (p.x, p.y, q.z, q.w)
        ):
            self.get_logger().error(
                f"{self.resolve_topic_name(contract.ACTIVE_GOAL.name)} in frame "
                f"'{msg.header.frame_id}' or not finite; the run keeps its goal"
            )
            return
        yaw = quaternion_yaw(q)
        goal = Pose2D(p.x, p.y, yaw)
        if (goal.x_m, goal.y_m) != (self._runner.goal.x_m, self._runner.goal.y_m):
            self._runner.drive_to(goal)
            self.get_logger().info(
                f"driving to the {self._runner.goal_source} goal ({p.x:.2f}, {p.y:.2f}): the run ends there"
            )

    def _on_realtime_tick(self) -> None:
        if not self._started or not self._got_first_command or self._runner.run_state.finished:
            return
        now = time.monotonic()
        if self._run_wall_start is None:
            self._run_wall_start = now
            self._run_sim_start = self._runner.sim_time_s
        period = self._runner.config.control_period_s
        due_steps = int((now - self._run_wall_start) / period)
        behind = due_steps - round((self._runner.sim_time_s - self._run_sim_start) / period)
        for _ in range(max(0, min(behind, 5))):  # catch up a little after a hiccup, never spiral
            stale = now - self._last_command_wall > self._params["command_timeout_s"]
            self._runner.advance_held(command_timed_out=stale)
            if self._runner.run_state.finished:
                break
        self._after_advance(now)

    def _after_advance(self, now: float) -> None:
        if self._run_wall_start is None:
            self._run_wall_start = now
            self._run_sim_start = 0.0
        if self._runner.run_state is not self._reported_state:
            self._reported_state = self._runner.run_state
            if self._runner.run_state.finished:
                self._run_wall_end = now  # the real-time factor is of the run, not of the idle time after it
            self._publish_diagnostics()
            if self._runner.run_state.finished:
                values = self._runner.diagnostic_values()
                self.get_logger().info(
                    f"run ended: {values['run_state']} at {values['sim_time_s']} s, min clearance "
                    f"{values['min_clearance_m']} m, contacts {values['contacts']}"
                )
        if not self._runner.run_state.finished:
            self._publish_step(now)

    # -- messages ---------------------------------------------------------------------------------
    def _publish_step(self, now: float, resend: bool = False) -> None:
        if not resend or self._messages is None:
            self._messages = self._build_messages(self._runner.measurement())
            self._step_wall = now
            self._stall_reports = 0
        self._publish_wall = now
        clock, odom, imu, wheels, tf = self._messages
        self._clock_pub.publish(clock)
        # The lockstep's inputs first (the preview node answers odometry), TF last.
        self._odom_pub.publish(odom)
        self._wheel_pub.publish(wheels)
        self._imu_pub.publish(imu)
        if not resend and tf is not None:  # tf2 warns of a transform repeated with its stamp
            self._tf_pub.publish(tf)

    def _message_templates(self) -> tuple[CdrTemplate, CdrTemplate, CdrTemplate, CdrTemplate, CdrTemplate]:
        """The step's messages as CDR templates (:class:`fdwev_node.cdr.CdrTemplate`) with their
        constant fields (frames, covariances, wheel offsets) set once; :meth:`_build_messages`
        writes in the step's values and the bytes are published as they are (rclpy's conversion
        of each message from Python cost more than the sim's step)."""
        n, floor = self._noise, self._floor_var

        def var(std: float) -> float:
            return max(std * std, floor)

        odom = Odometry()
        odom.header.frame_id = contract.ODOM_FRAME
        odom.child_frame_id = contract.BASE_FRAME
        odom.pose.covariance = _diagonal(
            var(n.position_std_m), var(n.position_std_m), floor, floor, floor, var(n.yaw_std_rad)
        )
        odom.twist.covariance = _diagonal(
            var(n.velocity_std_mps), var(n.velocity_std_mps), floor, floor, floor, var(n.yaw_rate_std_radps)
        )
        imu = Imu()
        imu.header.frame_id = contract.BASE_FRAME
        imu.orientation_covariance = _diagonal(floor, floor, var(n.yaw_std_rad))
        imu.angular_velocity_covariance = _diagonal(floor, floor, var(n.yaw_rate_std_radps))
        imu.linear_acceleration.z = GRAVITY_MPS2  # specific force of a level vehicle
        accel_var = var(n.acceleration_std_mps2)
        imu.linear_acceleration_covariance = _diagonal(accel_var, accel_var, floor)
        zero = ns_to_stamp(0)
        tf = TFMessage(transforms=[
            _transform(zero, contract.ODOM_FRAME, contract.BASE_FRAME, (0.0, 0.0, 0.0), 0.0),
            *(_transform(zero, contract.BASE_FRAME, frame, offset, 0.0)
              for frame, offset in zip(contract.WHEEL_FRAMES, self._wheel_offsets, strict=True)),
        ])
        wheels = WheelStates()
        wheels.header.frame_id = contract.BASE_FRAME
        stamp, pose = ["header.stamp.sec", "header.stamp.nanosec"], [f"transform.rotation.{c}" for c in "zw"]
        return (
            CdrTemplate(Clock(), ["clock.sec", "clock.nanosec"]),
            CdrTemplate(odom, [*stamp, "pose.pose.position.x", "pose.pose.position.y",
                               "pose.pose.orientation.z", "pose.pose.orientation.w", "twist.twist.linear.x",
                               "twist.twist.linear.y", "twist.twist.angular.z"]),
            CdrTemplate(imu, [*stamp, "orientation.z", "orientation.w", "angular_velocity.z",
                              "linear_acceleration.x", "linear_acceleration.y"]),
            CdrTemplate(wheels, [*stamp, *WHEEL_STATE_FIELDS]),
            CdrTemplate(tf, [f"transforms[{i}].{field}" for i in range(len(tf.transforms))
                             for field in (*stamp, *(["transform.translation.x", "transform.translation.y"]
                                                     if i == 0 else []), *pose)]),
        )


    def _build_messages(self, m: VehicleSample) -> tuple[bytes, bytes, bytes, bytes, bytes | None]:
        """The step's messages (CDR bytes) from the measurement; no TF without a subscriber to it."""
        sec, nanosec = divmod(self._runner.stamp_ns, NS_PER_S)
        clock, odom, imu, wheels, tf = self._templates
        qz, qw = _yaw_quaternion(m.yaw_rad)
        odom_bytes = odom.encode(sec, nanosec, m.x_m, m.y_m, qz, qw, m.vx_mps, m.vy_mps, m.yaw_rate_radps)
        imu_bytes = imu.encode(sec, nanosec, qz, qw, m.yaw_rate_radps, m.longitudinal_acceleration_mps2,
                               m.lateral_acceleration_mps2)
        wheel_values = np.array([getattr(m, name) for name in WHEEL_STATE_FIELDS], dtype=float).reshape(
            len(WHEEL_STATE_FIELDS), N_WHEELS
        )
        wheels_bytes = wheels.encode(sec, nanosec, *wheel_values.ravel().tolist())
        if not self._tf_pub.get_subscription_count():  # TF is for viewers and bags only
            return clock.encode(sec, nanosec), odom_bytes, imu_bytes, wheels_bytes, None
        places = [sec, nanosec, m.x_m, m.y_m, qz, qw]
        for angle in wheel_values[_STEERING_ROW].tolist():
            places += [sec, nanosec, *_yaw_quaternion(angle)]
        return clock.encode(sec, nanosec), odom_bytes, imu_bytes, wheels_bytes, tf.encode(*places)

    def _publish_diagnostics(self) -> None:
        values = self._runner.diagnostic_values()
        values["mode"] = self._mode
        values["plant"] = self._plant_name
        values["lockstep_stalls"] = str(self._stalls)
        values[contract.RUN_ID_KEY] = self._params[contract.RUN_ID_KEY]
        values["real_time_factor"] = f"{self._real_time_factor():.2f}"
        status = DiagnosticStatus(
            level=_LEVELS[self._runner.run_state],
            name=contract.SIM_RUN_STATUS,
            message=self._runner.run_state.value,
            hardware_id="fdwev_sim",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = ns_to_stamp(self._runner.stamp_ns)
        self._diag_pub.publish(msg)

    def _real_time_factor(self) -> float:
        if self._run_wall_start is None:
            return 0.0
        end = self._run_wall_end if self._run_wall_end is not None else time.monotonic()
        wall = end - self._run_wall_start
        return (self._runner.sim_time_s - self._run_sim_start) / wall if wall > 0.0 else 0.0

    def _log_rejection(self, stamp_s: float, reason: str) -> None:
        self.get_logger().error(
            f"rejected WheelCommand at {stamp_s:.3f} s: {reason}; "
            "holding the last valid command"
        )


def _transform(
    stamp: Any, parent: str, child: str, translation: tuple[float, float, float], yaw: float
) -> TransformStamped:
    """The transform ``parent -> child``: ``translation`` and a rotation by ``yaw`` about z."""
    t = TransformStamped()
    t.header.frame_id = parent
    t.child_frame_id = child
    _place(t, stamp, translation, yaw)
    return t


def _place(t: TransformStamped, stamp: Any, translation: tuple[float, float, float], yaw: float) -> None:
    """Set ``t``'s stamp, ``translation`` and rotation by ``yaw`` about z."""
    t.header.stamp = stamp
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = translation
    t.transform.rotation.z, t.transform.rotation.w = _yaw_quaternion(yaw)


def _diagonal(*variances: float) -> np.ndarray:
    """A row-major covariance matrix with these variances on the diagonal."""
    return np.diag(np.array(variances, dtype=float)).ravel()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(SimNode, args, label="fdwev_sim"))


if __name__ == "__main__":
    main()
