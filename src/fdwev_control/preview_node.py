"""Fuzzy preview node: one PreviewState per odometry sample (paper, section 4).

Subscribes ``vehicle/odom`` (nav_msgs/Odometry) and ``planning/trajectory``
(fdwev_msgs/ReferenceTrajectory, transient local); publishes ``control/preview``
(fdwev_msgs/PreviewState) with the odometry sample's stamp, computed by
:class:`fdwev_control.preview.PreviewComputer` (projection hinted with the last arc length; the
hint is dropped when a new trajectory arrives). A repeated stamp is answered by republishing the
last PreviewState, an older one is dropped (docs/ARCHITECTURE.md, lockstep rules; a
:class:`fdwev_common.lockstep_join.LockstepJoin` of the one input).

A trajectory that is not a path never replaces a valid one (the node keeps the last valid one).
Bad input (no trajectory yet, a trajectory that is not a path, odometry with non-finite fields)
publishes no PreviewState and an ERROR status on ``/diagnostics`` with the reason; the next good
sample is answered again and reported OK.

Parameters: the :class:`PreviewConfig` fields and ``fuzzy.<field>`` for every
:class:`FuzzyPreviewConfig` field, changeable while running (a set that makes an invalid
config is refused with the reason).
"""

from __future__ import annotations

from typing import Any

from fdwev_msgs.msg import PreviewState, ReferenceTrajectory
from rclpy.node import Node
from std_msgs.msg import Header

from fdwev_common import graph_contract as contract
from fdwev_common.lockstep_join import Arrival, LockstepJoin
from fdwev_common.path_geometry import ReferencePath
from fdwev_control import fuzzy_preview, preview
from fdwev_control.preview import PreviewComputer
from fdwev_control.tracking import PREVIEW_FIELDS, PreviewInfo, preview_values
from fdwev_msgs_py.conversions import ns_to_stamp, trajectory_from_msg
from fdwev_node import topics
from fdwev_node.cdr import CdrTemplates
from fdwev_node.diagnostics import InputFaultReporter
from fdwev_node.odometry import OdometrySample, decode_odometry, planar_odometry
from fdwev_node.parameters import ParameterSet, ParamSpec, config_from_values, config_specs
from fdwev_node.reader_gate import START_READER_SPECS, subscribe_once_read
from fdwev_node.runtime import run_node

NODE_NAME = contract.PREVIEW_NODE


def parameter_specs() -> list[ParamSpec]:
    return [*config_specs(preview.PreviewConfig), *config_specs(fuzzy_preview.FuzzyPreviewConfig, "fuzzy"),
            *START_READER_SPECS]


def computer_from(values: dict[str, Any]) -> PreviewComputer:
    return PreviewComputer(
        config_from_values(preview.PreviewConfig, values),
        config_from_values(fuzzy_preview.FuzzyPreviewConfig, values, "fuzzy"),
    )


#: The PreviewState as CDR bytes, one template per frame id (published as they are: no conversion
#: of a message from Python).
_PREVIEW_STATE = CdrTemplates(lambda frame_id: PreviewState(header=Header(frame_id=frame_id)),
                              ["header.stamp.sec", "header.stamp.nanosec", *PREVIEW_FIELDS])


def preview_bytes(info: PreviewInfo, stamp_ns: int, frame_id: str) -> bytes:
    """The CDR bytes of the PreviewState of ``info`` stamped ``stamp_ns``, in ``frame_id``."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    # The template packs each value as a double, as float() of it would be.
    return _PREVIEW_STATE.encode((frame_id,), sec, nanosec, *preview_values(info))


class PreviewNode(Node):
    """Thin adapter around :class:`PreviewComputer` (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._params = ParameterSet(self, parameter_specs(), on_change=self._on_parameters)
        self._computer = computer_from(self._params.values)
        self._preview_pub = topics.publisher(self, contract.PREVIEW)
        self._diag_pub = topics.publisher(self, contract.DIAGNOSTICS)
        topics.subscription(self, contract.TRAJECTORY, self._on_trajectory)
        subscribe_once_read(self, NODE_NAME, lambda: topics.subscription(
            self, contract.ODOM, self._on_odometry, raw=True))
        self._path: ReferencePath | None = None
        self._path_error = "no trajectory received yet"
        self._frame_id = "map"
        self._hint: float | None = None
        self._join: LockstepJoin[bytes] = LockstepJoin(("odometry",))
        self._faults = InputFaultReporter(self, self._diag_pub, contract.PREVIEW_STATUS, "no preview")

    def _on_parameters(self, changes: dict[str, Any]) -> str | None:
        try:
            self._computer = computer_from({**self._params.values, **changes})
        except ValueError as exc:
            return str(exc)
        return None

    def _on_trajectory(self, msg: ReferenceTrajectory) -> None:
        try:
            self._path = trajectory_from_msg(msg)
            self._path_error = ""
        except ValueError as exc:
            problem = f"trajectory unusable ({len(msg.points)} points): {exc}"
            if self._path is not None:
                # A bad plan never replaces a valid one (the tracker keeps it too).
                self.get_logger().error(f"{problem}; keeping the last valid trajectory")
                return
            self._path_error = problem
            self.get_logger().error(problem)
        self._frame_id = msg.header.frame_id or "map"
        self._hint = None

    def _on_odometry(self, data: bytes) -> None:
        msg, reason = decode_odometry(self, data)
        if msg is None:
            self._faults.report(self.get_clock().now().to_msg(), reason)
            return
        stamp = msg.stamp_ns
        arrival = self._join.offer("odometry", stamp, msg)
        if arrival is Arrival.REPEATED:
            self._preview_pub.publish(self._join.reply)
        if self._join.take(stamp) is None:
            return
        try:
            pose = planar_odometry(msg).pose
            if self._path is None:
                raise ValueError(self._path_error)
            info = self._computer.compute(self._path, pose.x_m, pose.y_m, pose.yaw_rad, self._hint)
        except ValueError as exc:
            self._report(msg, str(exc))
            return
        self._hint = info.arc_length_m
        out = preview_bytes(info, stamp, self._frame_id)
        self._preview_pub.publish(out)
        self._join.answer(stamp, out)
        self._report(msg, None)

    def _report(self, msg: OdometrySample, fault: str | None) -> None:
        if not self._faults.publishes(fault):
            return
        self._faults.report(ns_to_stamp(msg.stamp_ns), fault)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PreviewNode, args, label="fdwev_preview"))


if __name__ == "__main__":
    main()
