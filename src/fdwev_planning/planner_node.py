"""Planner node: the scenario in, the reference path and trajectory out (paper, section 3).

Parameters: ``scenario`` (name under config/scenarios or a file), ``set_speed_kmh`` (0: the
scenario's), ``vehicle_file`` ('' : config/vehicle.yaml), ``frame_id``, and every tunable of the
planner cores as ``apf.*``, ``smoothing.*``, ``speed.*``, ``planner.*`` and ``corridor_qp.*``
(defaults from the cores' config dataclasses; ranges checked, invalid values rejected with a
reason). ``smoothing.optimizer`` selects the stage after the paper's smoothing (``corridor_qp``,
default; ``none``: the paper's path); when it falls back to the paper's path the status is WARN
and says why.

Topics (planner outputs are reliable + transient local, depth 1, so late joiners get them):

* publishes ``planning/path`` (nav_msgs/Path), ``planning/trajectory``
  (fdwev_msgs/ReferenceTrajectory), ``planning/active_goal`` (geometry_msgs/PoseStamped: the goal
  of the plan on ``planning/trajectory``, the scenario's or the last accepted ``planning/goal``;
  the sim ends the run there), ``planning/obstacles`` (fdwev_msgs/ObstacleArray),
  ``planning/obstacle_markers`` (visualization_msgs/MarkerArray: obstacles and their inflated
  circles), and ``/diagnostics`` (status ``graph_contract.PLANNER_STATUS``, after every plan and
  at 1 Hz);
* subscribes ``planning/goal`` (geometry_msgs/PoseStamped: replan to this goal) and
  ``planning/obstacle_updates`` (fdwev_msgs/ObstacleArray: replace the obstacle set, replan). An
  empty update is refused (WARN on /diagnostics, the plan kept): a lost or default-constructed
  message must not clear the park and give a straight path through it; a set that really is
  empty has no use in a park whose scenario has obstacles.

Fixed for a run (read-only): ``scenario`` and ``vehicle_file``, as in every other node: the sim
keeps its park and its vehicle, so a planner that changed them mid-run would plan for a world the
car is not in; and ``frame_id``: the coordinates stay the sim's ``map`` ones whatever it says.

Replans also after a parameter change. A failed plan is reported on /diagnostics (ERROR, with
the reason) and the last valid path stays published. The start-up plan starts at the scenario's
start pose; later plans start where the vehicle is. With ``replan_from_odometry`` (default) the
first replan request subscribes to ``vehicle/odom`` (nav_msgs/Odometry) and plans once its
first sample is in (or after ``odometry_wait_s`` of wall time without one: from the scenario's
start, with a warning); from then on the node keeps the latest sample and replans at once from
its pose and forward speed. So a goal sent mid-run gives a path from the car, and a run without
replans costs no odometry callback in the planner nor a place in the lockstep sim's start-up
subscriber quorum (docs/ARCHITECTURE.md). Limitation: a plan from a car whose centre is inside an
obstacle's inflated circle (vehicle circle + safety margin; a normal pass can come that close)
fails like any plan from a blocked start: reported on /diagnostics, the last path kept, and the
request is not retried by itself.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from fdwev_msgs.msg import Obstacle, ObstacleArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from fdwev_common import graph_contract as contract
from fdwev_common.scenario import CircleObstacle, Pose2D, load_scenario
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_msgs_py.conversions import trajectory_to_msg
from fdwev_node import topics
from fdwev_node.diagnostics import diagnostic
from fdwev_node.odometry import OdometrySample, decode_odometry, planar_odometry, quaternion_yaw
from fdwev_node.parameters import ParameterSet, ParamSpec, config_from_values, config_specs
from fdwev_node.runtime import run_node
from fdwev_planning import path_optimizer
from fdwev_planning.apf import ApfConfig
from fdwev_planning.planner import PlannerConfig, PlanResult, inflation_radius_m, plan
from fdwev_planning.smoothing import CORRIDOR_QP, SmoothingConfig
from fdwev_planning.speed_profile import SpeedProfileConfig

NODE_NAME = contract.PLANNER_NODE

def parameter_specs() -> list[ParamSpec]:
    specs = [
        # Read-only, as the sim's and the other nodes' (module docstring, "Fixed for a run").
        ParamSpec("scenario", "park", "scenario name (config/scenarios/<name>.yaml) or file path",
                  read_only=True),
        ParamSpec("set_speed_kmh", 0.0, "set speed V_set; 0 takes the scenario's", 0.0, 200.0, unit="km/h"),
        ParamSpec("vehicle_file", "", "vehicle parameter file; empty: config/vehicle.yaml", read_only=True),
        ParamSpec("frame_id", "map", "frame of the published path and obstacles (the sim's odometry frame)",
                  read_only=True),
        ParamSpec("replan_from_odometry", True, "replans start at the latest /vehicle/odom pose and "
                  "speed (false: at the scenario's start)", read_only=True),
        ParamSpec("odometry_wait_s", 2.0, "wall time a first replan waits for /vehicle/odom before it "
                  "plans from the scenario's start", 0.0, 60.0, unit="s"),
    ]
    specs += config_specs(ApfConfig, "apf")
    specs += config_specs(SmoothingConfig, "smoothing")
    specs += config_specs(SpeedProfileConfig, "speed")
    specs += config_specs(PlannerConfig, "planner")
    specs += config_specs(path_optimizer.CorridorQpConfig, CORRIDOR_QP)
    return specs


def planner_config_from(values: dict[str, Any]) -> PlannerConfig:
    """The PlannerConfig from parameter values; raises ValueError naming a bad field."""
    base = config_from_values(PlannerConfig, values, "planner")
    config = dataclasses.replace(
        base,
        apf=config_from_values(ApfConfig, values, "apf"),
        smoothing=config_from_values(SmoothingConfig, values, "smoothing"),
        speed=config_from_values(SpeedProfileConfig, values, "speed"),
        corridor_qp=config_from_values(path_optimizer.CorridorQpConfig, values, CORRIDOR_QP),
    )
    return config


def _quaternion_z_w(yaw: float) -> tuple[float, float]:
    return math.sin(0.5 * yaw), math.cos(0.5 * yaw)


class PlannerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        """``kwargs`` go to rclpy's Node (e.g. ``context``, ``parameter_overrides``)."""
        super().__init__(NODE_NAME, **kwargs)
        self._params = ParameterSet(self, parameter_specs(), on_change=self._on_params_changed)
        self._config = planner_config_from(self._params.values)
        vehicle_file = self._params["vehicle_file"] or None
        self._vehicle = load_vehicle_params(vehicle_file)
        self._scenario = load_scenario(self._params["scenario"])
        self._goal: Pose2D | None = None
        self._obstacles: tuple[CircleObstacle, ...] | None = None
        self._last_result: PlanResult | None = None
        self._last_valid: PlanResult | None = None
        self._plans = 0
        self._failures = 0

        topics.subscription(self, contract.GOAL, self._on_goal)
        topics.subscription(self, contract.OBSTACLE_UPDATES, self._on_obstacles)
        self._path_pub = topics.publisher(self, contract.PATH)
        self._trajectory_pub = topics.publisher(self, contract.TRAJECTORY)
        self._active_goal_pub = topics.publisher(self, contract.ACTIVE_GOAL)
        self._obstacles_pub = topics.publisher(self, contract.OBSTACLES)
        self._markers_pub = topics.publisher(self, contract.OBSTACLE_MARKERS)
        self._diagnostics_pub = topics.publisher(self, contract.DIAGNOSTICS)
        # Replans from the car (module docstring): subscribed on the first replan request.
        self._odometry: OdometrySample | None = None
        self._odometry_subscription: Any = None
        self._odometry_timer: Any = None
        self._pending_replan: str | None = None
        self.create_timer(1.0, self._publish_diagnostics)
        self._replan("start-up")

    # -- inputs ----------------------------------------------------------------------------------
    def _on_params_changed(self, changes: dict[str, Any]) -> str | None:
        values = {**self._params.values, **changes}
        try:
            config = planner_config_from(values)
        except ValueError as exc:
            return str(exc)
        self._config = config
        # Replan once the new values are stored (the callback runs before they are).
        self._params.values.update(changes)
        self._request_replan("parameter change: " + ", ".join(sorted(changes)))
        return None

    def _on_odometry(self, data: bytes) -> None:
        sample, _ = decode_odometry(self, data)
        if sample is None:
            return  # the last good sample stays the car's pose
        self._odometry = sample  # only kept: checked when a replan needs it
        if self._pending_replan is not None:
            self._replan_pending()

    def _on_odometry_wait_over(self) -> None:
        self.get_logger().warning(
            f"no {self.resolve_topic_name(contract.ODOM.name)} within odometry_wait_s "
            f"({self._params['odometry_wait_s']:g} s): planning from the scenario's start"
        )
        self._replan_pending()

    def _replan_pending(self) -> None:
        if self._odometry_timer is not None:
            self.destroy_timer(self._odometry_timer)
            self._odometry_timer = None
        why, self._pending_replan = self._pending_replan, None
        if why is not None:
            self._replan(why)

    def _request_replan(self, why: str) -> None:
        """Replan now, or once the vehicle's pose is known (module docstring)."""
        if not self._params["replan_from_odometry"] or self._odometry is not None:
            self._replan(why)
            return
        self._pending_replan = why if self._pending_replan is None else f"{self._pending_replan}; {why}"
        if self._odometry_subscription is None:
            self._odometry_subscription = topics.subscription(
                self, contract.ODOM, self._on_odometry, raw=True
            )
        if self._odometry_timer is None:
            self._odometry_timer = self.create_timer(
                self._params["odometry_wait_s"], self._on_odometry_wait_over,
                clock=Clock(clock_type=ClockType.STEADY_TIME),  # wall time: sim time may stand still
            )

    def _on_goal(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values):
            self._report_bad_input("goal pose has non-finite fields; ignored")
            return
        frame = msg.header.frame_id or self._params["frame_id"]
        if frame != self._params["frame_id"]:
            expected = self._params["frame_id"]
            self._report_bad_input(f"goal in frame '{frame}', expected '{expected}'; ignored")
            return
        yaw = quaternion_yaw(q)
        self._goal = Pose2D(p.x, p.y, yaw)
        self._request_replan(f"new goal ({p.x:.2f}, {p.y:.2f})")

    def _on_obstacles(self, msg: ObstacleArray) -> None:
        obstacles = []
        for i, o in enumerate(msg.obstacles):
            finite = math.isfinite(o.x_m) and math.isfinite(o.y_m) and math.isfinite(o.radius_m)
            if not finite or o.radius_m <= 0.0:
                self._report_bad_input(
                    f"obstacle_updates[{i}] ('{o.id}') has a non-finite field or a radius <= 0; ignored"
                )
                return
            obstacles.append(CircleObstacle(o.id or f"obstacle_{i}", o.x_m, o.y_m, o.radius_m))
        if not obstacles:
            self._report_bad_input(
                "obstacle_updates: an empty update would declare the park free of obstacles; ignored "
                "(an update replaces the whole set: send the obstacles that remain)"
            )
            return
        self._obstacles = tuple(obstacles)
        self._request_replan(f"{len(obstacles)} new obstacles")

    # -- planning --------------------------------------------------------------------------------
    def _current_obstacles(self) -> tuple[CircleObstacle, ...]:
        return self._scenario.obstacles if self._obstacles is None else self._obstacles

    def _vehicle_start(self) -> tuple[Pose2D, float] | None:
        """The latest odometry as a start pose and forward speed, or None (none yet, or bad)."""
        if self._odometry is None:
            return None
        try:
            odom = planar_odometry(self._odometry)
        except ValueError as exc:
            self._report_bad_input(
                f"latest {self.resolve_topic_name(contract.ODOM.name)} unusable ({exc}); "
                "planning from the scenario start"
            )
            return None
        return odom.pose, max(odom.vx_mps, 0.0)

    def _replan(self, why: str) -> None:
        set_speed = self._params["set_speed_kmh"] or None
        start = self._vehicle_start()
        result = plan(
            self._scenario, self._vehicle, self._config,
            set_speed_kmh=set_speed, goal=self._goal, obstacles=self._current_obstacles(),
            start=None if start is None else start[0], initial_speed_mps=None if start is None else start[1],
        )
        if start is not None:
            why += f", from the vehicle at ({start[0].x_m:.2f}, {start[0].y_m:.2f})"
        self._plans += 1
        self._last_result = result
        self._publish_obstacles()
        if result.success:
            self._last_valid = result
            self._publish_path(result)
            d = result.diagnostics
            self.get_logger().info(
                f"planned ({why}): {d.path_length_m:.1f} m, max curvature {d.max_abs_curvature_1pm:.3f} 1/m, "
                f"min clearance {d.min_footprint_clearance_m:.2f} m, {d.total_ms:.1f} ms"
            )
            if d.optimizer_fell_back:
                self.get_logger().warning(f"{d.optimizer}: {d.optimizer_result}")
        else:
            self._failures += 1
            kept = "keeping the last valid path" if self._last_valid is not None else "no valid path yet"
            self.get_logger().error(f"planning failed ({why}): {result.reason}; {kept}")
        self._publish_diagnostics()

    # -- outputs ---------------------------------------------------------------------------------
    def _publish_path(self, result: PlanResult) -> None:
        assert result.path is not None
        stamp = self.get_clock().now().to_msg()
        frame = self._params["frame_id"]
        self._trajectory_pub.publish(trajectory_to_msg(result.path, stamp, frame))
        path_msg = Path()
        path_msg.header.stamp = stamp
        path_msg.header.frame_id = frame
        poses = []
        for x, y, yaw in zip(result.path.x, result.path.y, result.path.yaw, strict=True):
            pose = PoseStamped()
            pose.header = path_msg.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.z, pose.pose.orientation.w = _quaternion_z_w(float(yaw))
            poses.append(pose)
        path_msg.poses = poses
        self._path_pub.publish(path_msg)
        goal = self._scenario.goal if self._goal is None else self._goal
        goal_msg = PoseStamped()
        goal_msg.header = path_msg.header
        goal_msg.pose.position.x, goal_msg.pose.position.y = goal.x_m, goal.y_m
        goal_msg.pose.orientation.z, goal_msg.pose.orientation.w = _quaternion_z_w(goal.yaw_rad)
        self._active_goal_pub.publish(goal_msg)

    def _publish_obstacles(self) -> None:
        stamp = self.get_clock().now().to_msg()
        frame = self._params["frame_id"]
        obstacles = self._current_obstacles()
        array = ObstacleArray()
        array.header.stamp, array.header.frame_id = stamp, frame
        array.obstacles = [Obstacle(id=o.id, x_m=o.x_m, y_m=o.y_m, radius_m=o.radius_m) for o in obstacles]
        self._obstacles_pub.publish(array)
        inflation = inflation_radius_m(self._vehicle, self._config)
        markers = MarkerArray()
        clear = Marker(action=Marker.DELETEALL)
        clear.header.frame_id = frame
        markers.markers.append(clear)
        for i, o in enumerate(obstacles):
            layers = (("obstacles", o.radius_m, 1.5, 0.9), ("inflated", o.radius_m + inflation, 0.05, 0.25))
            for ns, radius, height, alpha in layers:
                m = Marker(ns=ns, id=i, type=Marker.CYLINDER, action=Marker.ADD)
                m.header.stamp, m.header.frame_id = stamp, frame
                m.pose.position.x, m.pose.position.y, m.pose.position.z = o.x_m, o.y_m, 0.5 * height
                m.pose.orientation.w = 1.0
                m.scale.x = m.scale.y = 2.0 * radius
                m.scale.z = height
                m.color.r, m.color.g, m.color.b, m.color.a = 0.8, 0.2, 0.1, alpha
                markers.markers.append(m)
        self._markers_pub.publish(markers)

    def _status_values(self) -> tuple[int, str, dict[str, str]]:
        result = self._last_result
        values = {"plans": str(self._plans), "failures": str(self._failures), "scenario": self._scenario.name}
        if result is None:
            return DiagnosticStatus.WARN, "not planned yet", values
        for key, value in result.diagnostics.as_dict().items():
            values[key] = f"{value:.4g}" if isinstance(value, float) else str(value)
        values["have_valid_path"] = str(self._last_valid is not None)
        if result.success and result.diagnostics.optimizer_fell_back:
            return DiagnosticStatus.WARN, f"path valid: {result.diagnostics.optimizer_result}", values
        if result.success:
            return DiagnosticStatus.OK, "path valid", values
        values["reason"] = result.reason
        return DiagnosticStatus.ERROR, f"planning failed: {result.reason}", values

    def _publish_diagnostics(self) -> None:
        self._publish_status(*self._status_values())

    def _report_bad_input(self, reason: str) -> None:
        self.get_logger().error(reason)
        self._publish_status(
            DiagnosticStatus.WARN, reason, {"plans": str(self._plans), "failures": str(self._failures)}
        )

    def _publish_status(self, level: int, message: str, values: dict[str, str]) -> None:
        stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(
            diagnostic(stamp, contract.PLANNER_STATUS, NODE_NAME, level, message, values)
        )


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlannerNode, args, label="fdwev_planner"))


if __name__ == "__main__":
    main()
