"""scripts/bench_step: the null graph passes its messages through every step, the composed graph's
callbacks are timed by node and topic, and rclpy's node class is left as it was."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import rclpy.node

from fdwev_common import graph_contract as contract
from fdwev_tools.bench import step

pytestmark = pytest.mark.ros


def test_the_null_graph_runs_every_step_with_and_without_the_recorders_subscriptions() -> None:
    # message_floor returns once the last of the steps has come round (it raises on a stall).
    with_recorder = step.message_floor(300, with_recorder=True)
    without = step.message_floor(300, with_recorder=False)
    assert math.isfinite(with_recorder) and with_recorder > 0.0
    assert math.isfinite(without) and without > 0.0


def test_every_step_topic_has_a_payload_of_its_type_with_the_steps_frames() -> None:
    from rclpy.serialization import deserialize_message

    from fdwev_node.topics import message_class

    payloads = step.step_payloads()
    assert set(payloads) == {topic.name for topic in step.STEP_TOPICS}
    odom = deserialize_message(payloads[contract.ODOM.name], message_class(contract.ODOM.type))
    assert (odom.header.frame_id, odom.child_frame_id) == (contract.ODOM_FRAME, contract.BASE_FRAME)
    tf = deserialize_message(payloads[contract.TF.name], message_class(contract.TF.type))
    assert len(tf.transforms) == 1 + len(contract.WHEEL_FRAMES)


def test_the_composed_graphs_lockstep_callbacks_are_timed_once_a_step(tmp_path: Path) -> None:
    create_subscription = rclpy.node.Node.create_subscription
    run = step.graph_step("cc", "park", 30.0, tmp_path / "cc")
    assert rclpy.node.Node.create_subscription is create_subscription
    assert run.steps > 100 and run.real_time_factor > 0.0
    for name in ("sim:chassis/wheel_cmd", "preview:vehicle/odom", "tracker:control/preview",
                 "chassis:control/steering_cmd"):
        timed = run.callbacks[name]
        assert abs(timed.calls - run.steps) <= 2, name  # the step in flight, a re-send
        assert timed.seconds > 0.0
    inside = sum(t.seconds for t in run.callbacks.values())
    assert 0.0 < inside < run.step_s * run.steps


def test_bench_step_refuses_a_repeat_count_below_one(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        step.main(["--repeats", "0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--repeats must be at least 1" in err[0]
