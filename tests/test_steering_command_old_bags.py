"""SteeringCommand gained the rear axle angle, the steering mode and the refusal: bags recorded
before decode by their own embedded definition, and read as mode-less commands with a straight
rear and no refusal."""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from fdwev_msgs_py.bag_types import MSG_DIR, fdwev_typestore, typestore_for_bag
from fdwev_msgs_py.conversions import steering_command_rear, steering_command_refusal
from fdwev_tools.bag_io import BagReader

TYPE = "fdwev_msgs/msg/SteeringCommand"
#: The message as it was before the rear angle and the mode were added.
OLD_LAYOUT = """std_msgs/Header header
float64 front_wheel_angle_rad
float64 steering_wheel_angle_rad
float64 curvature_1pm
float64 target_speed_mps
float64 target_acceleration_mps2
string controller
"""


def write_bag(path: Path, store, **fields) -> None:
    cls = store.types[TYPE]
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=3, nanosec=40), frame_id="base_link"
    )
    msg = cls(
        header=header, front_wheel_angle_rad=0.1, steering_wheel_angle_rad=1.6, curvature_1pm=0.03,
        target_speed_mps=8.0, target_acceleration_mps2=0.2, controller="mpc", **fields,
    )
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/control/steering_cmd", TYPE, typestore=store)
        writer.write(conn, 1000, store.serialize_cdr(msg, TYPE))


def read_back(path: Path):
    reader = BagReader(path)  # as the report reads a bag
    store = typestore_for_bag((t.msgtype, t.definition) for t in reader.topics)
    ((topic, _, raw),) = list(reader.messages())
    return store, store.deserialize_cdr(raw, topic.msgtype)


def test_a_bag_of_the_old_layout_decodes_as_a_mode_less_command(tmp_path: Path) -> None:
    old = get_typestore(Stores.ROS2_JAZZY)
    old.register(get_types_from_msg(OLD_LAYOUT, TYPE))
    write_bag(tmp_path / "old", old)
    store, msg = read_back(tmp_path / "old")
    assert store is not fdwev_typestore()
    assert (msg.front_wheel_angle_rad, msg.curvature_1pm, msg.controller) == (0.1, 0.03, "mpc")
    assert steering_command_rear(msg) == (0.0, "")
    assert steering_command_refusal(msg) == ""  # a command: no refusal in the old layout


def test_a_bag_of_the_current_layout_keeps_rear_angle_and_mode(tmp_path: Path) -> None:
    assert "rear_wheel_angle_rad" in (MSG_DIR / "SteeringCommand.msg").read_text()
    write_bag(tmp_path / "new", fdwev_typestore(), rear_wheel_angle_rad=-0.04, steering_mode="four_wheel",
              refusal="vehicle 5.02 m off the trajectory")
    store, msg = read_back(tmp_path / "new")
    assert store is fdwev_typestore()
    assert steering_command_rear(msg) == (-0.04, "four_wheel")
    assert steering_command_refusal(msg) == "vehicle 5.02 m off the trajectory"
