"""The corridor QP after the paper's smoothing: its constraints, `none`, fallbacks, smoothing."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fdwev_msgs.msg import ReferenceTrajectory
from nav_msgs.msg import Path
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fdwev_common import graph_contract as contract
from fdwev_common.footprint import VehicleFootprint
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.scenario import CircleObstacle, load_scenario
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_msgs_py.conversions import trajectory_from_msg
from fdwev_planning.clearance import ClearanceRequirement
from fdwev_planning.path_optimizer import CorridorQpConfig, optimize_path
from fdwev_planning.path_quality import best_fit_deviation_m, path_quality, prefix_wiggle_m
from fdwev_planning.planner import PlannerConfig, clearance_requirement, min_turn_radius_m, plan
from fdwev_planning.planner_node import PlannerNode
from fdwev_planning.smoothing import SmoothingConfig, smooth_path
from fdwev_tools.bench.planner import SPARSE_TERM

VEHICLE = load_vehicle_params()
PARK = load_scenario("park")
CONFIG = PlannerConfig()
PAPER_PATH = dataclasses.replace(CONFIG, smoothing=dataclasses.replace(CONFIG.smoothing, optimizer="none"))
#: The corridor QP with its sparse curvature term on, as scripts/bench_planner measures it.
SPARSE = CorridorQpConfig(**SPARSE_TERM)
#: Curvature bound no bend of the park can keep: the QP is infeasible.
IMPOSSIBLE = dataclasses.replace(CONFIG, corridor_qp=CorridorQpConfig(curvature_margin=0.99))


@pytest.fixture(scope="module")
def park_paths():
    return plan(PARK, VEHICLE, PAPER_PATH), plan(PARK, VEHICLE, CONFIG)


def test_the_optimised_park_path_keeps_clearance_curvature_bound_and_fixed_start_and_goal(park_paths) -> None:
    paper, optimized = park_paths
    assert optimized.success, optimized.reason
    d = optimized.diagnostics
    assert (d.optimizer, d.optimizer_result) == ("corridor_qp", "optimized")
    path = optimized.path
    # Hard constraints: body clearance, the paper's circle model, the park, |kappa| <= 1/R_min.
    assert d.min_footprint_clearance_m >= CONFIG.required_footprint_clearance_m
    assert d.min_centre_clearance_m >= VEHICLE.circle_radius_m
    assert d.min_boundary_clearance_m >= 0.0
    assert np.max(np.abs(path.curvature)) <= (1.0 - CONFIG.corridor_qp.curvature_margin) / min_turn_radius_m(
        VEHICLE, CONFIG
    )
    # The start pose is the car's (the paper's quintic only approximates its heading), the start
    # curvature the paper's path's, the goal position the scenario's.
    p = paper.path
    start = PARK.start
    np.testing.assert_allclose([path.x[0], path.y[0], path.yaw[0]], [start.x_m, start.y_m, start.yaw_rad],
                               atol=1e-9)
    assert abs(p.yaw[0] - start.yaw_rad) > 0.01
    assert path.curvature[0] == pytest.approx(p.curvature[0], abs=1e-9)
    np.testing.assert_allclose([path.x[-1], path.y[-1]], [PARK.goal.x_m, PARK.goal.y_m], atol=1e-9)
    # The speed profile is the optimised path's: one path for every consumer.
    assert len(optimized.speed.speed_mps) == len(path)
    np.testing.assert_array_equal(path.speed, optimized.speed.speed_mps)


def test_the_optimised_park_path_is_smoother_than_the_papers(park_paths) -> None:
    paper, optimized = park_paths
    requirement = clearance_requirement(PARK.obstacles, PARK.bounds_m, VEHICLE, CONFIG)
    before, after = path_quality(paper.path, requirement), path_quality(optimized.path, requirement)
    assert after.peak_curvature_1pm < before.peak_curvature_1pm
    assert after.integrated_curvature_sq_1pm < 0.5 * before.integrated_curvature_sq_1pm
    assert after.peak_curvature_rate_1pm2 < before.peak_curvature_rate_1pm2


def test_none_keeps_the_papers_path_bit_for_bit(park_paths) -> None:
    paper, _ = park_paths
    smoothed = smooth_path(paper.apf.points_m, PAPER_PATH.smoothing)  # the park's first smoothing
    path = paper.path
    pairs = ((path.x, smoothed.x_m), (path.y, smoothed.y_m), (path.curvature, smoothed.curvature_1pm))
    for ours, theirs in pairs:
        np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(path.yaw, np.unwrap(smoothed.yaw_rad))
    assert (paper.diagnostics.optimizer, paper.diagnostics.optimizer_result) == ("none", "off")


def test_an_infeasible_qp_falls_back_to_the_papers_path_and_says_so(park_paths) -> None:
    paper, _ = park_paths
    result = plan(PARK, VEHICLE, IMPOSSIBLE)
    assert result.success, result.reason
    d = result.diagnostics
    assert d.optimizer_fell_back
    assert d.optimizer_result.startswith("fallback to the paper's path: ")
    assert "infeasible" in d.optimizer_result
    np.testing.assert_array_equal(result.path.x, paper.path.x)
    np.testing.assert_array_equal(result.path.speed, paper.path.speed)


def _wiggly_line(amplitude_m: float, wavelength_m: float, length_m: float = 120.0) -> ReferencePath:
    s = np.linspace(0.0, length_m, int(length_m / 0.25) + 1)
    # Zero offset, slope and curvature at the start: the fixed start of a straight line.
    envelope = np.clip(s / 20.0, 0.0, 1.0) ** 3
    y = 30.0 + amplitude_m * envelope * np.sin(2.0 * math.pi * s / wavelength_m)
    return ReferencePath(10.0 + s, y)


def _requirement(obstacles: tuple[CircleObstacle, ...] = ()) -> ClearanceRequirement:
    return ClearanceRequirement(
        obstacles, (0.0, 0.0, 150.0, 60.0), VehicleFootprint.from_vehicle(VEHICLE),
        CONFIG.required_footprint_clearance_m, VEHICLE.circle_radius_m, min_turn_radius_m(VEHICLE, CONFIG),
    )


def test_a_wiggly_path_comes_out_straight() -> None:
    wiggly = _wiggly_line(0.3, 40.0)
    result = optimize_path(wiggly, _requirement(), 0.25, CorridorQpConfig())
    assert result.path is not None, result.reason
    assert prefix_wiggle_m(wiggly, 60.0) > 0.25
    assert prefix_wiggle_m(result.path, 60.0) < 0.05
    requirement = _requirement()
    before, after = path_quality(wiggly, requirement), path_quality(result.path, requirement)
    assert after.peak_curvature_1pm < 0.5 * before.peak_curvature_1pm
    assert after.integrated_curvature_sq_1pm < 0.1 * before.integrated_curvature_sq_1pm
    assert after.curvature_sign_changes < before.curvature_sign_changes


def _arc(curvature_1pm: float, length_m: float = 100.0) -> ReferencePath:
    s = np.linspace(0.0, length_m, int(length_m / 0.25) + 1)
    return ReferencePath(10.0 + np.sin(curvature_1pm * s) / curvature_1pm,
                         20.0 + (1.0 - np.cos(curvature_1pm * s)) / curvature_1pm)


def test_the_sparse_term_turns_a_long_arc_into_a_short_bend_and_a_straight() -> None:
    # Nothing asks for the arc's bend; the start heading and the goal position are fixed, so the
    # path must turn towards the goal once: the sparse term makes that one short bend at the start.
    arc = _arc(0.004)
    requirement = _requirement()
    without = dataclasses.replace(SPARSE, sparse_curvature_weight_1pm2=0.0)
    plain = optimize_path(arc, requirement, 0.25, without)
    sparse = optimize_path(arc, requirement, 0.25, SPARSE)
    assert plain.path is not None and sparse.path is not None, (plain.reason, sparse.reason)

    def wiggle_after_start_bend(path: ReferencePath) -> float:
        after = path.s >= 25.0
        return best_fit_deviation_m(path.x[after], path.y[after])

    assert wiggle_after_start_bend(plain.path) > 1.0  # squared curvature alone keeps a long arc
    assert wiggle_after_start_bend(sparse.path) < 0.2
    assert np.max(np.abs(sparse.path.curvature[sparse.path.s >= 25.0])) < 0.25 * 0.004
    # The start pose (the input's) and the goal position stay fixed.
    path = sparse.path
    np.testing.assert_allclose([path.x[0], path.y[0], path.yaw[0]], [arc.x[0], arc.y[0], arc.yaw[0]],
                               atol=1e-9)
    np.testing.assert_allclose([path.x[-1], path.y[-1]], [arc.x[-1], arc.y[-1]], atol=1e-9)


def test_the_sparse_term_keeps_a_straight_allowed_wiggly_line_straight_within_the_target() -> None:
    wiggly = _wiggly_line(0.3, 40.0)
    result = optimize_path(wiggly, _requirement(), 0.25, SPARSE)
    assert result.path is not None, result.reason
    # The bench's target for a stretch no obstacle bends (issue 17: 0.03 m over the first 60 m).
    assert prefix_wiggle_m(result.path, 60.0) <= 0.03
    assert path_quality(result.path, _requirement()).straight_section_wiggle_m <= 0.03


def test_more_rounds_converge_on_the_straight_line_instead_of_growing_a_zigzag() -> None:
    # Each round linearises about the last one's points; their curvature must be the points' own
    # (module docstring, step 1), else a zigzag between them grows by a factor every round.
    peaks = []
    for rounds in (3, 7):
        config = CorridorQpConfig(iterations=rounds)
        result = optimize_path(_wiggly_line(0.3, 40.0), _requirement(), 0.25, config)
        assert result.path is not None, result.reason
        peaks.append(float(np.max(np.abs(result.path.curvature))))
    assert peaks[1] <= peaks[0] + 1e-4
    assert peaks[1] < 1e-3


def test_the_clearance_corridor_binds_where_an_obstacle_stands_beside_the_line() -> None:
    # The straight line would pass 1.0 m from the obstacle's surface; the vehicle circle needs 2.8 m.
    obstacle = CircleObstacle("post", 70.0, 30.0 + 1.0 + 1.5, 1.5)
    result = optimize_path(_wiggly_line(0.3, 40.0), _requirement((obstacle,)), 0.25, CorridorQpConfig())
    assert result.path is not None, result.reason
    clearance = result.clearance
    assert clearance.min_centre_clearance_m >= VEHICLE.circle_radius_m
    assert clearance.min_footprint_clearance_m >= CONFIG.required_footprint_clearance_m
    # The constraint is active: the path goes no further from the obstacle than the corridor asks.
    active = VEHICLE.circle_radius_m + CONFIG.corridor_qp.corridor_margin_m + 0.1
    assert clearance.min_centre_clearance_m < active


@pytest.mark.parametrize("heading_error_rad", [0.05, -0.14, 0.3])
def test_the_optimised_path_leaves_the_start_at_the_cars_heading(heading_error_rad: float) -> None:
    line = _wiggly_line(0.0, 40.0)
    result = optimize_path(line, _requirement(), 0.25, CorridorQpConfig(), start_yaw_rad=heading_error_rad)
    assert result.path is not None, result.reason
    assert result.path.yaw[0] == pytest.approx(heading_error_rad, abs=1e-6)
    assert (result.path.x[0], result.path.y[0]) == pytest.approx((line.x[0], line.y[0]))


def test_a_start_heading_the_corridor_cannot_take_keeps_the_inputs_heading() -> None:
    # A post just left of the start: turning 0.3 rad left at once would put the body on it.
    post = CircleObstacle("post", 17.0, 30.0 + VEHICLE.circle_radius_m + 0.3, 0.2)
    requirement = _requirement((post,))
    line = _wiggly_line(0.0, 40.0)
    result = optimize_path(line, requirement, 0.25, CorridorQpConfig(), start_yaw_rad=0.3)
    assert result.path is not None, result.reason
    assert result.path.yaw[0] == pytest.approx(0.0, abs=1e-6)
    beyond = optimize_path(line, requirement, 0.25, CorridorQpConfig(), start_yaw_rad=0.5)
    assert beyond.path is not None and beyond.path.yaw[0] == pytest.approx(0.0, abs=1e-6)


def test_no_room_anywhere_is_a_failure_with_the_reason() -> None:
    wall = tuple(CircleObstacle(f"w{k}", 40.0 + 2.0 * k, 31.0, 1.0) for k in range(5))
    result = optimize_path(_wiggly_line(0.3, 40.0), _requirement(wall), 0.25,
                           CorridorQpConfig(max_offset_m=1.0))
    assert result.path is None and "keeps the clearance at point" in result.reason


@pytest.mark.parametrize(
    ("settings", "field"),
    [({"optimizer": "bogus"}, "optimizer"), ({"iterations": 0}, "iterations"),
     ({"curvature_margin": 1.0}, "curvature_margin"),
     ({"sparse_curvature_weight_1pm2": -0.1}, "sparse_curvature_weight_1pm2"),
     ({"sparse_curvature_scale_1pm": 0.0}, "sparse_curvature_scale_1pm")],
)
def test_invalid_optimizer_settings_are_rejected_naming_the_field(settings: dict, field: str) -> None:
    # The configs check themselves when built (one declaration per field: fdwev_common.param_schema).
    with pytest.raises(ValueError, match=field):
        if "optimizer" in settings:
            SmoothingConfig(**settings)
        else:
            CorridorQpConfig(**settings)


LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def test_the_node_publishes_one_path_and_warns_on_a_fallback(ros_graph) -> None:
    node = ros_graph.add(PlannerNode(context=ros_graph.context, parameter_overrides=[
        Parameter("corridor_qp.curvature_margin", value=0.99), Parameter("odometry_wait_s", value=0.2),
    ]))
    assert node.get_parameter("smoothing.optimizer").value == "corridor_qp"
    assert node.describe_parameter("corridor_qp.point_spacing_m").description
    probe = ros_graph.node("optimizer_probe")
    trajectories: list[ReferenceTrajectory] = []
    paths: list[Path] = []
    statuses: list[DiagnosticStatus] = []
    probe.create_subscription(ReferenceTrajectory, "/planning/trajectory", trajectories.append, LATCHED)
    probe.create_subscription(Path, "/planning/path", paths.append, LATCHED)
    def on_diagnostics(msg: DiagnosticArray) -> None:
        statuses.extend(s for s in msg.status if s.name == contract.PLANNER_STATUS)

    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)
    ros_graph.spin_until(lambda: trajectories and paths and statuses, 10.0, "the start-up plan")
    assert statuses[-1].level == DiagnosticStatus.WARN
    assert "fallback to the paper's path" in statuses[-1].message
    rejected = node.set_parameters([Parameter("smoothing.optimizer", value="bogus")])[0]
    assert not rejected.successful and "smoothing.optimizer" in rejected.reason
    assert node.set_parameters([Parameter("corridor_qp.curvature_margin", value=0.1)])[0].successful
    ros_graph.spin_until(lambda: len(trajectories) > 1 and len(paths) > 1, 10.0, "the replanned path")
    ros_graph.spin_until(lambda: statuses[-1].level == DiagnosticStatus.OK, 10.0, "the OK status")
    # Both topics carry the optimised path (the one the speed profile was planned on).
    optimized = plan(PARK, VEHICLE, CONFIG).path
    trajectory = trajectory_from_msg(trajectories[-1])
    np.testing.assert_allclose(trajectory.x, optimized.x)
    np.testing.assert_allclose(trajectory.speed, optimized.speed)
    np.testing.assert_allclose([p.pose.position.y for p in paths[-1].poses], optimized.y)
