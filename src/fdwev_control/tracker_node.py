"""Tracker node: one SteeringCommand per odometry sample from the selected path tracker (CC, MPC or a plugin).

Subscribes ``vehicle/odom`` (nav_msgs/Odometry), ``planning/trajectory``
(fdwev_msgs/ReferenceTrajectory, transient local), ``control/preview``
(fdwev_msgs/PreviewState) and ``chassis/steering_mode`` (fdwev_msgs/SteeringMode, transient
local); publishes ``control/steering_cmd`` (fdwev_msgs/SteeringCommand),
``control/status`` (fdwev_msgs/ControllerStatus) and ``/diagnostics``.

Lockstep (docs/ARCHITECTURE.md, step 3): the node buffers odometry and PreviewState by stamp and
computes one command once it holds both of the same stamp, stamped with it; time steps come only
from stamps. A repeated odometry stamp is answered by republishing the last command and status;
an older sample is dropped (one :class:`fdwev_common.lockstep_join.LockstepJoin` of the two).

Controllers: parameter ``controller`` names one of :func:`controller_registry`: the built-in
``cc`` and ``mpc``, and every :class:`fdwev_control.tracking.ControllerPlugin` another installed
package registers as an entry point of group ``fdwev.controllers`` (a plugin that cannot be loaded
is logged as an error, naming its entry point, and left out). It can be set while running
(standard parameter services); an unknown name or an invalid value is refused with the reason at
once. The callback only validates: the new controller (and its numba compile, cached on disk and
warmed by ``scripts/setup``) is built on a worker thread while the old one keeps driving, and
swapped in on the executor thread when it is ready (with ``prime_other_controllers`` the other
built-in controllers are built once, and thrown away, before the node is ready: numba's first use
in the process is then not on a live switch's build thread, where it would starve the executor).
The build starts after the parameter call returns, so a batch (one ``set_parameters`` call:
``ros2 param load`` of a dump) gives one build and one log line. A controller that then fails to build is
logged as an error, the node keeps the old one and sets its parameters back to the values it was
built from. A steering mode change that comes with a build takes effect with the new controller. A
switch is bumpless: the new controller is reset to the last command and the steering actuator's
angle and rate limits (``steering_actuator.*`` of the vehicle file) keep the published command
continuous.
``<name>.<field>`` parameters are declared from each controller's config dataclass (``cc.*`` from
CcConfig, ``mpc.*`` from MpcConfig); its model fields (delays, adhesion) come from the vehicle
file and the ``scenario``, or from a named ``model_mismatch`` override
(:mod:`fdwev_common.model_mismatch`). The measured solve time is reported in ControllerStatus and
used for nothing else.

Steering mode: the chassis owns it (its ``steering_mode`` and ``four_wheel_ratio_min/max``
parameters) and publishes it latched on ``chassis/steering_mode``; the tracker has no mode
parameter of its own, so the two cannot disagree. It computes no command before the chassis' mode
has arrived (the step's inputs stay buffered until the sim re-sends it, so the first command is
always computed for the chassis' mode), then follows every change live: a controller with
``set_steering`` (CC, MPC) gets the model of the mode, bumpless, and its commands carry both axle
angles and the mode. A mode the active controller cannot track (``crab``: no yaw model tracks
it; ``four_wheel`` missing for ``mpc.rear_steering: free``) is logged as an error with the reason
and not taken: the commands keep their mode, which the chassis then refuses (it holds the wheels
and ramps the torque down). The launcher refuses such a combination before starting
(:func:`fdwev_tools.launch.check_steering_mode`). A controller swap that cannot track the
chassis' mode is refused with the reason. A controller without ``set_steering`` sends mode-less
commands: the chassis steers the rear by its mode.

A trajectory that cannot be used (empty, non-finite, fewer than 2 usable points) never replaces a
valid one: the node keeps driving the last valid trajectory and says so in an ERROR status on
``/diagnostics`` (``rejected_trajectories`` counts them).
Bad input gets no command (nothing is computed from garbage) and an ERROR status on
``/diagnostics`` naming the reason: odometry with non-finite fields or a non-finite PreviewState,
or bytes on ``vehicle/odom`` or ``control/preview`` that are no such message (both are subscribed
raw and decoded here, :mod:`fdwev_node.odometry`, :mod:`fdwev_node.cdr`) (in lockstep the sim
re-sends the step, and a foreign message's garbage heals with the re-send),
or no usable trajectory yet (start-up: the re-send waits for the planner's latched trajectory).
Valid input the tracker cannot command from gets an explicit *refusal*, a SteeringCommand of
the step with ``refusal`` naming the reason and NaN values, and the same ERROR status: a stale
trajectory (older than ``trajectory_max_age_s`` behind the odometry stamp, when that is > 0; the
planner publishes once, latched, so the default 0 disables the age check), a vehicle farther
than ``max_lateral_deviation_m`` from the trajectory (it no longer describes the situation), or
a non-finite controller output. The refusal is the step's reply, like a command (a re-send gets
it again, nothing recomputed), and the chassis answers it with its minimum-risk stop (a lockstep
sim would otherwise wait for the step's command for ever). When good input returns the
controller is reset to the last command (bumpless) and an OK status is published.
"""


from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from fdwev_msgs.msg import ControllerStatus, PreviewState, ReferenceTrajectory, SteeringCommand, SteeringMode
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from fdwev_common import graph_contract as contract
from fdwev_common.lateral_model import AxleSteering
from fdwev_common.lockstep_join import Arrival, LockstepJoin
from fdwev_common.model_mismatch import LoopModel, quantity_names
from fdwev_common.param_schema import model_fields
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.plugin_registry import load_plugins
from fdwev_common.vehicle_params import VehicleParams
from fdwev_control import cc_controller
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.tracking import (
    PLUGIN_GROUP,
    PREVIEW_FIELDS,
    ControllerPlugin,
    PathTracker,
    PreviewInfo,
    TrackingInput,
    preview_values,
)
from fdwev_msgs_py.conversions import ns_to_stamp, stamp_to_ns, trajectory_from_msg
from fdwev_node import topics
from fdwev_node.cdr import CdrDecoder, CdrTemplates, decode_or_report
from fdwev_node.diagnostics import InputFaultReporter, diagnostic
from fdwev_node.odometry import OdometrySample, decode_odometry, planar_odometry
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

NODE_NAME = contract.TRACKER_NODE
#: How often the executor looks at a controller build under way (wall clock) [s].
BUILD_CHECK_PERIOD_S = 0.02
#: The interpreter's thread switch interval while a build runs (Python's default is 0.005 s) [s].
BUILD_SWITCH_INTERVAL_S = 0.0005
_NS = 1_000_000_000
_PREVIEW_STATE = CdrDecoder(PreviewState)


def steering_command_template(controller: str, steering_mode: str) -> SteeringCommand:
    """The tracker's command with its constant fields: the template of its CDR bytes."""
    return SteeringCommand(header=Header(frame_id=contract.BASE_FRAME), controller=controller,
                           steering_mode=steering_mode)


#: The fields the tracker writes per step into the template's bytes.
STEERING_COMMAND_FIELDS = [
    "header.stamp.sec", "header.stamp.nanosec", "front_wheel_angle_rad", "steering_wheel_angle_rad",
    "curvature_1pm", "target_speed_mps", "target_acceleration_mps2", "rear_wheel_angle_rad",
]
#: The command as CDR bytes (published as they are: no conversion of a message from Python).
_STEERING_COMMAND = CdrTemplates(steering_command_template, STEERING_COMMAND_FIELDS)


class TrackingRefusal(ValueError):
    """Valid inputs the tracker cannot command from (module docstring): answered by a refusal."""


def _build_mpc(vehicle: VehicleParams, config: MpcConfig) -> PathTracker:
    # Imported here: numba, OSQP and SciPy load only in a process that builds an MPC (a CC run's
    # launcher and tracker start without them).
    from fdwev_control.mpc_controller import MpcTracker

    return MpcTracker(vehicle, config)


def _check_mpc(vehicle: VehicleParams, config: MpcConfig, steering: AxleSteering) -> str:
    """The MPC's refusals of a build and of a steering mode, without the build (ControllerPlugin)."""
    return config.vehicle_problem(vehicle) or config.steering_problem(steering.mode)


BUILTIN_CONTROLLERS: dict[str, ControllerPlugin] = {
    "cc": ControllerPlugin(cc_controller.CcTracker, cc_controller.CcConfig),
    "mpc": ControllerPlugin(_build_mpc, MpcConfig, _check_mpc),
}


def controller_registry() -> tuple[dict[str, ControllerPlugin], list[str]]:
    """The built-in controllers and the installed plugins (entry points of PLUGIN_GROUP), and
    one message per plugin left out, naming its entry point and why."""
    return load_plugins(
        PLUGIN_GROUP, "controller", ControllerPlugin, BUILTIN_CONTROLLERS, _check_default_config
    )


def _check_default_config(name: str, plugin: ControllerPlugin) -> None:
    if plugin.config_class is not None:
        # Its parameters and its default config must build here, not crash the node later.
        specs = config_specs(plugin.config_class, name)
        defaults = {spec.name: spec.default for spec in specs}
        config_from_values(plugin.config_class, defaults, name)
        known = quantity_names()
        unknown = [q.quantity for _f, q in model_fields(plugin.config_class) if q.quantity not in known]
        if unknown:
            raise ValueError(f"assumes the unknown model quantity {unknown[0]!r}")


def parameter_specs(registry: dict[str, ControllerPlugin] | None = None) -> list[ParamSpec]:
    """The node's parameters, with ``<name>.<field>`` for every controller of ``registry``
    (default: the built-in ones)."""
    registry = BUILTIN_CONTROLLERS if registry is None else registry
    specs = [
        *loop_model_specs(),
        *START_READER_SPECS,
        ParamSpec("controller", "cc", "path-tracking controller", choices=tuple(registry)),
        ParamSpec(
            "prime_other_controllers",
            True,
            "build the other built-in controllers once before the node is ready (numba's first use "
            "in the process), so that a live switch takes effect at once and does not load them on "
            "its build thread while the executor runs; off for runs that never switch (a sweep's)",
            read_only=True,
        ),
        ParamSpec(
            "trajectory_max_age_s",
            0.0,
            "a trajectory older than this behind the odometry stamp "
            "is stale (0: no age check; the planner publishes once, latched)",
            0.0,
            1e6,
            unit="s",
        ),
        ParamSpec(
            "max_lateral_deviation_m",
            5.0,
            "the tracker refuses to command (the chassis stops the car) while the vehicle is farther "
            "than this from the trajectory",
            0.1,
            1000.0,
            unit="m",
        ),
    ]
    for name, plugin in registry.items():
        if plugin.config_class is not None:
            specs += config_specs(plugin.config_class, name)
    return specs


def controller_config(
    registry: dict[str, ControllerPlugin], name: str, model: LoopModel, values: dict[str, Any]
) -> Any:
    """The config of controller ``name`` from its ``<name>.*`` parameter values and the loop
    ``model`` (its model fields); None without a config class. Raises ValueError naming a bad value."""
    config_class = registry[name].config_class
    if config_class is None:
        return None
    return config_from_values(config_class, values, name, model.quantities())


def apply_steering(controller: PathTracker, steering: AxleSteering) -> bool:
    """Give a mode-aware controller the mode's model; False for one without ``set_steering``."""
    set_steering = getattr(controller, "set_steering", None)
    if set_steering is None:
        return False
    set_steering(steering)
    return True


def build_controller(
    registry: dict[str, ControllerPlugin], name: str, model: LoopModel, values: dict[str, Any]
) -> PathTracker:
    """The controller ``name`` for the loop ``model`` with its config from the ``<name>.*``
    parameter values; raises ValueError naming a bad value."""
    config = controller_config(registry, name, model, values)
    try:
        return registry[name].build(model.vehicle, config)
    except ValueError:
        raise
    except Exception as exc:  # a plugin's own failure is a refusal with its reason, not a crash
        raise ValueError(f"controller '{name}' could not be built: {type(exc).__name__}: {exc}") from exc


class TrackerNode(Node):
    """Thin adapter around the PathTracker of the ``controller`` parameter (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._registry, problems = controller_registry()
        for problem in problems:
            self.get_logger().error(problem)
        self._params = ParameterSet(self, parameter_specs(self._registry), on_change=self._on_parameters)
        self._model = loop_model_from(self._params.values)
        self._vehicle = self._model.vehicle
        self._controller_name = self._params["controller"]
        # The topics first: discovery (the recorder's, the sim's start) goes on while the
        # controllers are built; what arrives meanwhile waits in the queues (the lockstep sim
        # re-sends its step until it is answered).
        self._cmd_pub = topics.publisher(self, contract.STEERING_CMD)
        self._status_pub = topics.publisher(self, contract.CONTROL_STATUS)
        self._diag_pub = topics.publisher(self, contract.DIAGNOSTICS)
        topics.subscription(self, contract.TRAJECTORY, self._on_trajectory)
        topics.subscription(self, contract.PREVIEW, self._on_preview, raw=True)  # decoded here
        topics.subscription(self, contract.STEERING_MODE, self._on_steering_mode)
        subscribe_once_read(self, NODE_NAME, lambda: topics.subscription(
            self, contract.ODOM, self._on_odometry, raw=True))
        self._controller = build_controller(
            self._registry, self._controller_name, self._model, self._params.values
        )
        # The chassis' mode (None until its message arrives; chassis/steering_mode).
        self._steering: AxleSteering | None = None
        self._steering_error = "no steering mode from the chassis yet (chassis/steering_mode)"
        self._mode_aware = False
        self._mode_received = False
        if self._params["prime_other_controllers"]:
            self._prime_other_controllers()
        #: The parameter values the running controller was built from (restored after a failed build).
        self._built_values = dict(self._params.values)
        self._reverting = False
        self._build_wanted = False
        self._build_thread: threading.Thread | None = None
        self._switch_interval_s = sys.getswitchinterval()
        self._built: tuple[str, dict[str, Any], PathTracker | ValueError] | None = None
        # Runs only while a build is queued or under way (reset by the parameter callback).
        self._build_timer = self.create_timer(
            BUILD_CHECK_PERIOD_S, self._on_build_timer, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self._build_timer.cancel()
        self._path: ReferencePath | None = None
        self._path_stamp_ns = 0
        self._path_error = "no trajectory received yet"
        self._rejected_trajectories = 0
        self._rejected_inputs = 0  # undecodable odometry or preview bytes (a foreign publisher's)
        self._join: LockstepJoin[tuple[bytes | SteeringCommand, ControllerStatus | None]] = LockstepJoin(
            ("odometry", "preview")
        )
        self._last_angle = 0.0
        self._last_cmd_ns: int | None = None
        self._faults = InputFaultReporter(self, self._diag_pub, contract.TRACKER_STATUS, "no command")

    @property
    def controller_name(self) -> str:
        return self._controller_name

    # -- parameters -------------------------------------------------------------------------------
    def _on_parameters(self, changes: dict[str, Any]) -> str | None:
        """Validate at once; a controller (re)build is queued, never run here (module docstring)."""
        if self._reverting:
            return None
        values = {**self._params.values, **changes}
        name = values["controller"]
        prefixes = {key.split(".", 1)[0] for key in changes}
        try:
            for prefix in prefixes & set(self._registry):
                controller_config(self._registry, prefix, self._model, values)  # raises naming a bad value
            config = controller_config(self._registry, name, self._model, values)
            if self._steering is not None:
                problem = getattr(config, "steering_problem", lambda _mode: "")(self._steering.mode)
                if problem:
                    raise ValueError(problem)
            if name != self._controller_name or name in prefixes or self._build_wanted:
                # Queued: built once after this call and the rest of its batch (one set_parameters
                # call, as `ros2 param load` sends, reaches here once per parameter).
                self._build_wanted = True
                self._build_timer.reset()
        except ValueError as exc:
            if self._steering is not None:
                return f"{exc} (the chassis' steering mode is '{self._steering.mode}')"
            return str(exc)
        return None

    def _prime_other_controllers(self) -> None:
        """Build each other built-in controller once, before the run: the first use of numba in the
        process (its registries, the cached functions) then happens here, not on the build thread
        of a live switch, where it would starve the executor of the interpreter lock."""
        for name in BUILTIN_CONTROLLERS:
            if name != self._controller_name:
                with contextlib.suppress(ValueError):  # a bad value is refused when it is selected
                    build_controller(self._registry, name, self._model, self._params.values)

    @property
    def build_pending(self) -> bool:
        """A controller build is queued or running (the old controller drives meanwhile)."""
        return self._build_wanted or self._build_thread is not None

    def _on_build_timer(self) -> None:
        """Executor thread: swap in a finished build, start a queued one, else stop checking."""
        if self._build_thread is not None and self._built is not None:
            self._swap_built()
        if self._build_wanted and self._build_thread is None:
            self._start_build()
        if not self.build_pending:
            self._build_timer.cancel()

    def _start_build(self) -> None:
        """Build the controller of the current values on a worker thread."""
        self._build_wanted = False
        values = dict(self._params.values)
        name = values["controller"]

        def build() -> None:
            try:
                controller: PathTracker | ValueError = build_controller(
                    self._registry, name, self._model, values
                )
            except ValueError as exc:
                controller = exc
            self._built = (name, values, controller)

        # Hand the interpreter lock back to the executor often while the build runs.
        sys.setswitchinterval(BUILD_SWITCH_INTERVAL_S)
        self._build_thread = threading.Thread(target=build, name="controller_build", daemon=True)
        self._build_thread.start()

    def _swap_built(self) -> None:
        """A build is done: swap it in bumplessly, or keep the old controller."""
        assert self._build_thread is not None and self._built is not None
        self._build_thread.join()
        sys.setswitchinterval(self._switch_interval_s)
        (name, values, controller), self._built, self._build_thread = self._built, None, None
        if isinstance(controller, ValueError):
            self._refuse_build(name, values, str(controller))
            return
        try:
            mode_aware = self._steering is not None and apply_steering(controller, self._steering)
        except ValueError as exc:
            self._refuse_build(name, values, str(exc))
            return
        controller.reset(self._last_angle)
        old, self._controller, self._controller_name = self._controller_name, controller, name
        self._mode_aware, self._built_values = mode_aware, values
        self.get_logger().info(f"controller {old} -> {name}, reset to {self._last_angle:.5f} rad")

    def _refuse_build(self, name: str, values: dict[str, Any], reason: str) -> None:
        """The build failed: the node goes on with its controller and its parameters say so."""
        message = f"controller {name} not built, keeping {self._controller_name}: {reason}"
        self.get_logger().error(message)
        self._diag_pub.publish(
            diagnostic(self.get_clock().now().to_msg(), contract.TRACKER_STATUS, NODE_NAME,
                       DiagnosticStatus.ERROR, message, {"controller": self._controller_name})
        )
        restore = [
            Parameter(key, value=self._built_values[key])
            for key, value in values.items()
            if (key == "controller" or key.startswith(f"{name}.")) and self._built_values.get(key) != value
        ]
        self._reverting = True
        try:
            self.set_parameters(restore)
        finally:
            self._reverting = False

    def _on_steering_mode(self, msg: SteeringMode) -> None:
        """Follow the chassis' mode (module docstring): bumpless, or refused with the reason."""
        self._mode_received = True
        try:
            steering = AxleSteering(msg.steering_mode, msg.four_wheel_ratio_min, msg.four_wheel_ratio_max)
            mode_aware = apply_steering(self._controller, steering)
        except ValueError as exc:
            kept = f"; commands stay in '{self._steering.mode}'" if self._steering is not None else ""
            self._steering_error = (
                f"the chassis' steering mode '{msg.steering_mode}' cannot be tracked by controller "
                f"'{self._controller_name}': {exc}{kept}"
            )
            self.get_logger().error(self._steering_error)
            return
        if self._steering is not None and steering != self._steering:
            self.get_logger().info(
                f"steering mode {self._steering.mode} -> {steering.mode} "
                f"(chassis, {stamp_to_ns(msg.header.stamp) / _NS:.3f} s)"
            )
        self._steering, self._mode_aware, self._steering_error = steering, mode_aware, ""

    # -- inputs -----------------------------------------------------------------------------------
    def _on_trajectory(self, msg: ReferenceTrajectory) -> None:
        try:
            path = trajectory_from_msg(msg)
        except ValueError as exc:
            problem = f"trajectory unusable ({len(msg.points)} points): {exc}"
            self._rejected_trajectories += 1
            if self._path is None:
                self._path_error = problem
                return
            # A bad plan never replaces a valid one: the vehicle keeps the path it is on.
            message = f"{problem}; keeping the last valid trajectory"
            self.get_logger().error(message)
            values = {"controller": self._controller_name,
                      "rejected_trajectories": str(self._rejected_trajectories)}
            self._diag_pub.publish(
                diagnostic(msg.header.stamp, contract.TRACKER_STATUS, NODE_NAME, DiagnosticStatus.ERROR,
                           message, values)
            )
            return
        self._path, self._path_stamp_ns, self._path_error = path, stamp_to_ns(msg.header.stamp), ""

    def _on_odometry(self, data: bytes) -> None:
        msg, reason = decode_odometry(self, data)
        if msg is None:
            self._report_undecodable(reason)
            return
        stamp = msg.stamp_ns
        if self._join.offer("odometry", stamp, msg) is Arrival.REPEATED:
            # Only odometry: the preview node answers the same re-sent step too.
            cmd, status = self._join.reply
            self._cmd_pub.publish(cmd)
            if status is not None:  # None: a refusal, the controller did not run
                self._status_pub.publish(status)
            return
        self._try_answer(stamp)

    def _report_undecodable(self, reason: str) -> None:
        """An input fault for bytes that are no message of their topic (dropped, never raised),
        counted as ``rejected_inputs`` (a fault counter: the outcome is degraded)."""
        self._rejected_inputs += 1
        values = {"controller": self._controller_name, "rejected_inputs": str(self._rejected_inputs)}
        self._faults.report(self.get_clock().now().to_msg(), reason, values)

    def _on_preview(self, data: bytes) -> None:
        msg, reason = decode_or_report(self, _PREVIEW_STATE.decode, data, "preview state")
        if msg is None:
            self._report_undecodable(reason)
            return
        stamp = stamp_to_ns(msg.header.stamp)
        if self._join.offer("preview", stamp, msg) is Arrival.FRESH:
            self._try_answer(stamp)

    # -- answering --------------------------------------------------------------------------------
    def _try_answer(self, stamp: int) -> None:
        if not self._mode_received:
            return  # the inputs stay buffered; the sim re-sends the step (module docstring)
        inputs = self._join.take(stamp)
        if inputs is None:
            return
        odom_msg, preview_msg = inputs["odometry"], inputs["preview"]
        try:
            inp = self._tracking_input(stamp, odom_msg, preview_msg)
        except TrackingRefusal as exc:
            self._refuse(stamp, odom_msg, str(exc))
            return
        except ValueError as exc:
            self._report(odom_msg, str(exc))
            return
        if self._faults.fault is not None:
            self._controller.reset(self._last_angle)  # recovery: continue from the last command
        start = time.perf_counter()
        out = self._controller.step(inp)
        solve_ms = 1e3 * (time.perf_counter() - start)  # reported only, never used to decide
        if not math.isfinite(out.front_wheel_angle_rad) or not math.isfinite(out.curvature_1pm):
            self._refuse(stamp, odom_msg, f"controller {self._controller_name} returned a non-finite command")
            return
        angle, limits = self._limit(stamp, out.front_wheel_angle_rad)
        mode = self._command_mode()
        sec, nanosec = divmod(stamp, _NS)
        cmd = _STEERING_COMMAND.encode(
            (self._controller_name, mode),
            sec, nanosec, angle, self._vehicle.chassis.steering_ratio * angle, float(out.curvature_1pm),
            inp.preview.reference_speed_mps, inp.preview.reference_acceleration_mps2,
            float(out.rear_wheel_angle_rad) if mode else 0.0,
        )
        status = ControllerStatus()
        status.header.stamp = ns_to_stamp(stamp)
        status.header.frame_id = contract.BASE_FRAME
        status.controller = self._controller_name
        status.solve_time_ms = solve_ms
        status.solver_status = out.solver_status
        status.iterations = int(out.iterations)
        status.fallback_used = bool(out.fallback_used)
        status.active_constraints = [*out.active_constraints, *limits]
        status.cost = float(out.cost)
        self._cmd_pub.publish(cmd)
        self._status_pub.publish(status)
        self._join.answer(stamp, (cmd, status))
        self._last_angle, self._last_cmd_ns = angle, stamp
        self._report(odom_msg, None)

    def _command_mode(self) -> str:
        """The steering mode the commands name ("" for a controller that knows no modes)."""
        return self._steering.mode if self._mode_aware and self._steering is not None else ""

    def _refuse(self, stamp: int, odom_msg: OdometrySample, reason: str) -> None:
        """Answer the step with a refusal naming ``reason`` (module docstring), kept as the
        step's reply like a command: a re-sent step gets the same refusal, nothing recomputed."""
        cmd = steering_command_template(self._controller_name, self._command_mode())
        cmd.header.stamp = ns_to_stamp(stamp)
        cmd.front_wheel_angle_rad = cmd.steering_wheel_angle_rad = cmd.curvature_1pm = math.nan
        cmd.target_speed_mps = cmd.target_acceleration_mps2 = cmd.rear_wheel_angle_rad = math.nan
        cmd.refusal = reason
        self._cmd_pub.publish(cmd)  # no ControllerStatus: the controller did not run
        self._join.answer(stamp, (cmd, None))
        self._report(odom_msg, reason)

    def _tracking_input(
        self, stamp: int, odom_msg: OdometrySample, preview_msg: Any
    ) -> TrackingInput:
        """The controller's input, or ValueError naming what is wrong with the inputs
        (TrackingRefusal where they are valid but cannot be tracked)."""
        odom = planar_odometry(odom_msg)
        if self._steering is None:
            raise ValueError(self._steering_error)
        if self._path is None:
            raise ValueError(self._path_error)  # start-up: the re-send waits for the latched plan
        max_age = self._params["trajectory_max_age_s"]
        age_s = (stamp - self._path_stamp_ns) / _NS
        if max_age > 0.0 and age_s > max_age:
            raise TrackingRefusal(f"trajectory stale: {age_s:.3f} s old (trajectory_max_age_s {max_age})")
        values = tuple(map(float, preview_values(preview_msg)))
        if not all(map(math.isfinite, values)):
            bad = [f for f, v in zip(PREVIEW_FIELDS, values, strict=True)
                   if not math.isfinite(v)]
            raise ValueError("preview has non-finite " + ", ".join(bad))
        info = PreviewInfo(*values)
        if info.preview_distance_m <= 0.0:
            raise ValueError(f"preview distance must be positive, got {info.preview_distance_m}")
        limit = self._params["max_lateral_deviation_m"]
        if abs(info.lateral_deviation_m) > limit:
            raise TrackingRefusal(
                f"vehicle {info.lateral_deviation_m:.2f} m off the trajectory "
                f"(max_lateral_deviation_m {limit})"
            )
        return TrackingInput(
            stamp_s=stamp / _NS,
            x_m=odom.pose.x_m,
            y_m=odom.pose.y_m,
            yaw_rad=odom.pose.yaw_rad,
            vx_mps=odom.vx_mps,
            vy_mps=odom.vy_mps,
            yaw_rate_radps=odom.yaw_rate_radps,
            preview=info,
            path=self._path,
        )

    def _limit(self, stamp: int, angle: float) -> tuple[float, list[str]]:
        """The steering actuator's angle and rate limits of the vehicle file (dt from stamps)."""
        limits: list[str] = []
        actuator = self._vehicle.steering_actuator
        max_angle = actuator.angle_limit_rad
        if abs(angle) > max_angle:
            angle = math.copysign(max_angle, angle)
            limits.append("node_angle_limit")
        if self._last_cmd_ns is not None:
            max_step = actuator.rate_limit_radps * (stamp - self._last_cmd_ns) / _NS
            change = angle - self._last_angle
            if abs(change) > max_step:
                angle = self._last_angle + math.copysign(max_step, change)
                limits.append("node_rate_limit")
        return float(angle), limits

    def _report(self, odom_msg: OdometrySample, fault: str | None) -> None:
        if not self._faults.publishes(fault):
            return
        values = {"controller": self._controller_name, "stamp_ns": str(odom_msg.stamp_ns)}
        self._faults.report(ns_to_stamp(odom_msg.stamp_ns), fault, values)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(TrackerNode, args, label="fdwev_tracker"))


if __name__ == "__main__":
    main()
