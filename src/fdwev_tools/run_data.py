"""A recorded run, read from its bag alone into time series (no ROS graph needed).

The report, the metrics and the tests read runs through :func:`load_run`. Messages are decoded
with rosbags and the project's registered .msg definitions; topics are the graph contract's
(:mod:`fdwev_common.graph_contract`), resolved in the namespace the graph ran in. A damaged bag
gives what is readable (:class:`fdwev_tools.bag_io.BagReader`); samples holding NaN or inf, and
messages that do not decode, are left out. Each such problem is one line in
:attr:`RunData.problems`.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdwev_common import graph_contract as contract
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.run_outcome import fault_counts
from fdwev_msgs_py.bag_types import typestore_for_bag
from fdwev_msgs_py.conversions import steering_command_rear, steering_command_refusal, trajectory_from_msg
from fdwev_tools.bag_io import BagError, BagReader

#: The topics a run is read from.
_READ_TOPICS = (
    contract.ODOM, contract.IMU, contract.PREVIEW, contract.STEERING_CMD, contract.CONTROL_STATUS,
    contract.TRAJECTORY, contract.OBSTACLES, contract.DIAGNOSTICS,
)


def _stamp_s(header: Any) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def _yaw_from_quaternion(q: Any) -> float:
    return float(np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y**2 + q.z**2)))


@dataclass
class RunData:
    """Time series of one run; each ``*_t`` array holds the header stamps [s] of its series."""

    bag: Path
    odom_t: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    vx_mps: np.ndarray
    #: Body lateral velocity and yaw rate (odometry twist in base_link) [m/s], [rad/s].
    vy_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    imu_t: np.ndarray
    lateral_accel_mps2: np.ndarray
    preview_t: np.ndarray
    preview_time_s: np.ndarray
    preview_distance_m: np.ndarray
    reference_speed_mps: np.ndarray
    steering_t: np.ndarray
    steering_wheel_angle_rad: np.ndarray
    target_speed_mps: np.ndarray
    #: The commanded single-track axle angles [rad] (the rear is 0 in commands without a mode).
    front_wheel_angle_rad: np.ndarray
    rear_wheel_angle_rad: np.ndarray
    controllers: list[str]
    status_t: np.ndarray
    solve_time_ms: np.ndarray
    fallbacks: int
    trajectory: ReferencePath | None
    obstacles: list[tuple[str, float, float, float]]
    #: The steering mode each command names, in the bag's order ("" in a bag recorded before the
    #: field existed, or from a controller that knows no modes).
    steering_modes: list[str] = field(default_factory=list)
    #: The sim's last run status (key-values of its graph_contract.SIM_RUN_STATUS diagnostic).
    sim_status: dict[str, str] = field(default_factory=dict)
    #: The chassis' last allocation status (graph_contract.CHASSIS_STATUS): its fallback counts.
    chassis_status: dict[str, str] = field(default_factory=dict)
    #: The graph's fault counters (fdwev_common.run_outcome.FAULT_COUNTERS), the highest value recorded.
    faults: dict[str, int] = field(default_factory=dict)
    #: Messages per topic, as readable in the bag.
    message_counts: dict[str, int] = field(default_factory=dict)
    #: What was wrong with the bag and left out, one line each (damaged splits, NaN samples).
    problems: list[str] = field(default_factory=list)


def graph_namespace(recorded_topics: list[str]) -> str:
    """The namespace a recorded graph ran in: the one of its odometry topic ("/" without one);
    ValueError when the bag holds the odometry of several graphs."""
    suffix = "/" + contract.ODOM.name
    found = sorted({t[: -len(suffix)] or "/" for t in recorded_topics if t.endswith(suffix)})
    if len(found) > 1:
        raise ValueError(f"the bag holds the graphs of the namespaces {', '.join(found)}; name one")
    return found[0] if found else "/"


def _recorded_name(topic: contract.Topic, namespace: str, recorded: dict[str, int]) -> str:
    """The bag's name of ``topic`` for the graph in ``namespace``: a graph-wide topic
    (``/diagnostics``) is in the namespace when the launcher remapped it there, else global."""
    moved = contract.graph_topic_name(topic.name, namespace)
    return moved if moved in recorded else contract.resolve(topic.name, namespace)


def load_run(bag: str | Path, namespace: str | None = None) -> RunData:
    """Decode the topics the report needs from a bag directory, for the graph in ``namespace``
    (None: the bag's one graph, :func:`graph_namespace`); BagError when it holds no usable
    odometry."""
    bag = Path(bag)
    reader = BagReader(bag)
    problems = list(reader.warnings)
    undecodable: dict[str, int] = {}
    odom: list[tuple[float, ...]] = []
    imu: list[tuple[float, float]] = []
    preview: list[tuple[float, ...]] = []
    steering: list[tuple[float, ...]] = []
    controllers: list[str] = []
    steering_modes: list[str] = []
    status: list[tuple[float, float]] = []
    fallbacks = 0
    trajectory_msg = None
    obstacles: list[tuple[str, float, float, float]] = []
    sim_status: dict[str, str] = {}
    chassis_status: dict[str, str] = {}
    faults: dict[str, int] = {}
    counts: dict[str, int] = {}
    for bag_topic in reader.topics:
        counts[bag_topic.topic] = counts.get(bag_topic.topic, 0) + bag_topic.message_count
    # A bag older than a message change decodes by its own definitions.
    store = typestore_for_bag((t.msgtype, t.definition) for t in reader.topics)
    ns = graph_namespace(list(counts)) if namespace is None else namespace
    topics = {_recorded_name(t, ns, counts): t for t in _READ_TOPICS}
    recorded_as = {t: name for name, t in topics.items()}
    for bag_topic, _log_time, raw in reader.messages(set(topics)):
        try:
            msg = store.deserialize_cdr(raw, bag_topic.msgtype)
        except Exception:  # damaged bytes in an intact record: rosbags' decoder fails in many ways
            undecodable[bag_topic.topic] = undecodable.get(bag_topic.topic, 0) + 1
            continue
        topic = topics[bag_topic.topic]
        if topic is contract.ODOM:
            p = msg.pose.pose
            odom.append(
                (_stamp_s(msg.header), p.position.x, p.position.y,
                 _yaw_from_quaternion(p.orientation), msg.twist.twist.linear.x,
                 msg.twist.twist.linear.y, msg.twist.twist.angular.z)
            )
        elif topic is contract.IMU:
            imu.append((_stamp_s(msg.header), msg.linear_acceleration.y))
        elif topic is contract.PREVIEW:
            preview.append(
                (_stamp_s(msg.header), msg.preview_time_s, msg.preview_distance_m,
                 msg.reference_speed_mps)
            )
        elif topic is contract.STEERING_CMD:
            if steering_command_refusal(msg):
                continue  # a step the tracker refused: no command (the chassis' fallback answered it)
            rear, mode = steering_command_rear(msg)
            steering.append((_stamp_s(msg.header), msg.steering_wheel_angle_rad, msg.target_speed_mps,
                             msg.front_wheel_angle_rad, rear))
            controllers.append(msg.controller)
            steering_modes.append(mode)
        elif topic is contract.CONTROL_STATUS:
            status.append((_stamp_s(msg.header), msg.solve_time_ms))
            fallbacks += int(msg.fallback_used)
        elif topic is contract.TRAJECTORY:
            trajectory_msg = msg  # the last plan is the one driven
        elif topic is contract.OBSTACLES:
            obstacles = [(o.id, o.x_m, o.y_m, o.radius_m) for o in msg.obstacles]
        elif topic is contract.DIAGNOSTICS:
            for st in msg.status:
                values = {kv.key: kv.value for kv in st.values}
                with contextlib.suppress(ValueError):  # a foreign node's non-numeric value
                    fault_counts(st.name, values, faults)
                if st.name == contract.SIM_RUN_STATUS:
                    sim_status = values
                elif st.name == contract.CHASSIS_STATUS and "fallback_episodes" in values:
                    chassis_status = values
    problems += [f"{bag}: {n} {topic} message(s) do not decode; left out" for topic, n in undecodable.items()]
    trajectory = None
    if trajectory_msg is not None and len(trajectory_msg.points) >= 2:
        try:
            # rosbags' decoded message has the fields of fdwev_msgs/ReferenceTrajectory.
            trajectory = trajectory_from_msg(trajectory_msg)
        except ValueError as err:
            problems.append(
                f"{bag}: the last {recorded_as[contract.TRAJECTORY]} is unusable ({err}); no reference path"
            )

    def cols(rows: list[tuple], n: int, topic: str) -> list[np.ndarray]:
        """Columns of the rows, one row per stamp: the sim re-sends a step (same stamp, same
        content) while it waits for its command, and a bag may hold both copies. Rows holding
        NaN or inf are left out (and counted in the problems)."""
        arr = np.array(rows, dtype=float).reshape(-1, n)
        finite = np.isfinite(arr).all(axis=1)
        if not finite.all():
            problems.append(f"{bag}: {np.count_nonzero(~finite)} {topic} sample(s) hold NaN or inf; "
                            "left out")
            arr = arr[finite]
        _, first = np.unique(arr[:, 0], return_index=True)
        arr = arr[np.sort(first)]
        return [arr[:, i] for i in range(n)]

    odom_c = cols(odom, 7, recorded_as[contract.ODOM])
    if odom_c[0].size == 0:
        held = f" (its {len(odom)} hold NaN or inf)" if odom else ""
        raise BagError(f"{bag}: no usable {recorded_as[contract.ODOM]} sample{held}; nothing to report")
    imu_c = cols(imu, 2, recorded_as[contract.IMU])
    prev_c = cols(preview, 4, recorded_as[contract.PREVIEW])
    steer_c = cols(steering, 5, recorded_as[contract.STEERING_CMD])
    stat_c = cols(status, 2, recorded_as[contract.CONTROL_STATUS])
    return RunData(
        bag=bag,
        odom_t=odom_c[0], x_m=odom_c[1], y_m=odom_c[2], yaw_rad=odom_c[3], vx_mps=odom_c[4],
        vy_mps=odom_c[5], yaw_rate_radps=odom_c[6],
        imu_t=imu_c[0], lateral_accel_mps2=imu_c[1],
        preview_t=prev_c[0], preview_time_s=prev_c[1], preview_distance_m=prev_c[2],
        reference_speed_mps=prev_c[3],
        steering_t=steer_c[0], steering_wheel_angle_rad=steer_c[1], target_speed_mps=steer_c[2],
        front_wheel_angle_rad=steer_c[3], rear_wheel_angle_rad=steer_c[4],
        controllers=controllers, steering_modes=steering_modes,
        status_t=stat_c[0], solve_time_ms=stat_c[1], fallbacks=fallbacks,
        trajectory=trajectory, obstacles=obstacles, sim_status=sim_status,
        chassis_status=chassis_status, faults=faults, message_counts=counts,
        problems=problems,
    )
