"""MCAP bags with fdwev_msgs types written through rosbags read back with the .msg definitions."""

from __future__ import annotations

from pathlib import Path

from mcap_ros2.reader import read_ros2_messages
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from fdwev_msgs_py.bag_types import fdwev_typestore
from msg_samples import MESSAGE_TYPES, as_plain, message_class, sample_message


def _write_bag(path: Path) -> None:
    store = fdwev_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for i, name in enumerate(MESSAGE_TYPES):
            conn = writer.add_connection(f"/sample/{name}", f"fdwev_msgs/msg/{name}", typestore=store)
            # Serialised by rclpy (the graph's own CDR), stored and decoded by rosbags.
            writer.write(conn, 1000 + i, serialize_message(sample_message(message_class(name))))


def test_bag_with_custom_types_reads_back_through_registered_definitions(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _write_bag(bag)
    store = fdwev_typestore()
    seen = {}
    with Reader(bag) as reader:
        for conn, _stamp, raw in reader.messages():
            seen[conn.msgtype.rsplit("/", 1)[-1]] = store.deserialize_cdr(raw, conn.msgtype)
    assert sorted(seen) == sorted(MESSAGE_TYPES)
    for name, decoded in seen.items():
        original = as_plain(sample_message(message_class(name)))
        assert as_plain(decoded) == original, name


def test_bag_decodes_with_an_independent_mcap_reader(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _write_bag(bag)
    (mcap_file,) = bag.glob("*.mcap")
    names = {m.channel.topic.rsplit("/", 1)[-1]: m.ros_msg for m in read_ros2_messages(str(mcap_file))}
    assert sorted(names) == sorted(MESSAGE_TYPES)
    wheel = names["WheelCommand"]
    expected = sample_message(message_class("WheelCommand"))
    assert list(wheel.torque_nm) == list(expected.torque_nm)
