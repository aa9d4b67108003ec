"""Preview node in-process: one PreviewState per odometry stamp, repeats republished, bad input."""

from __future__ import annotations

import pytest
from fdwev_msgs.msg import PreviewState

from fdwev_control.preview import PreviewComputer
from fdwev_msgs_py.conversions import stamp_to_ns
from test_tracker_node_lockstep import DT_NS, SPEED, Rig, _straight


def _wait_previews(rig: Rig, count: int) -> PreviewState:
    rig.graph.spin_until(lambda: len(rig.previews) >= count, 10.0, f"{count} previews")
    return rig.previews[-1]


def test_no_trajectory_gives_a_diagnostic_and_no_preview(ros_graph) -> None:
    rig = Rig(ros_graph)
    rig.odom_pub.publish(rig.odometry(0, 1.0, 0.0))
    ros_graph.spin_until(lambda: any("fdwev_preview" in d for d in rig.diagnostics), 10.0, "diagnostic")
    assert "no trajectory received yet" in next(d for d in rig.diagnostics if "fdwev_preview" in d)
    assert rig.previews == []


def test_preview_per_sample_matches_the_core_and_repeats_are_republished(ros_graph) -> None:
    rig = Rig(ros_graph)
    rig.publish_path(_straight())
    ros_graph.spin_until(lambda: rig.preview._path is not None, 10.0, "trajectory")
    rig.odom_pub.publish(rig.odometry(5 * DT_NS, 10.0, 0.3))
    msg = _wait_previews(rig, 1)
    assert stamp_to_ns(msg.header.stamp) == 5 * DT_NS
    expected = PreviewComputer().compute(_straight(), 10.0, 0.3, 0.0)
    assert msg.preview_time_s == pytest.approx(expected.preview_time_s)
    assert msg.preview_distance_m == pytest.approx(expected.preview_time_s * SPEED)
    assert msg.lateral_deviation_m == pytest.approx(0.3)
    assert msg.preview_lateral_offset_m == pytest.approx(-0.3)
    rig.odom_pub.publish(rig.odometry(5 * DT_NS, 50.0, 2.0))  # same stamp, other content
    again = _wait_previews(rig, 2)
    assert again.lateral_deviation_m == msg.lateral_deviation_m
