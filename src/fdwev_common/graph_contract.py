"""The graph contract: every topic of the graph once, with its type, QoS class and endpoints.

Names are relative (``vehicle/odom``): a node resolves them in its namespace, so
``--ros-args -r __ns:=/car1`` moves the node and its topics together, and a remap
(``-r vehicle/odom:=odom``) or a change of a name here is one change for every node and tool.
``/clock``, ``/diagnostics``, ``/tf`` and ``/tf_static`` stay absolute, as ROS expects them (the
time source of ``use_sim_time``, the diagnostics aggregator and tf2 look there); a graph started
in a namespace remaps each of them into it (:func:`namespace_remaps`, as Nav2's multi-robot
bring-up does for ``/tf``), so two graphs in one domain share no topic: above all not the
``/clock`` of two lockstep sims, which would break each other's sim time.

Also here: the node names and the names of the statuses each node publishes on
``/diagnostics``. Message classes and QoS profiles come from these entries in
:mod:`fdwev_node.topics`; this module is plain data (no ROS import), so the bag readers use it too.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class QosClass(enum.Enum):
    """The graph's two QoS classes (profiles in :mod:`fdwev_node.topics`)."""

    #: Sensor, command and status streams: reliable (the lockstep must not lose a step), depth 10.
    STREAM = "stream"
    #: The planner's outputs and the chassis' steering mode: reliable and transient local, so a
    #: late joiner gets the last one.
    LATCHED = "latched"


# -- nodes ----------------------------------------------------------------------------------------
SIM_NODE = "sim"
PLANNER_NODE = "planner"
PREVIEW_NODE = "preview"
TRACKER_NODE = "tracker"
CHASSIS_NODE = "chassis"
RECORDER_NODE = "recorder"
#: The launcher's own node, which follows the sim's run status.
SUPERVISOR_NODE = "launch_supervisor"
#: The nodes of the graph (the launcher starts them).
GRAPH_NODES = (SIM_NODE, PLANNER_NODE, PREVIEW_NODE, TRACKER_NODE, CHASSIS_NODE, RECORDER_NODE)
#: The nodes that run on sim time and so subscribe to ``/clock`` (every node but the sim).
SIM_TIME_NODES = (PLANNER_NODE, PREVIEW_NODE, TRACKER_NODE, CHASSIS_NODE, RECORDER_NODE)

# -- frames (REP-105) -----------------------------------------------------------------------------
#: The world frame of the scenario, the path and the obstacles.
MAP_FRAME = "map"
#: The odometry frame; map -> odom is the identity here (the simulated odometry does not drift).
ODOM_FRAME = "odom"
#: The vehicle's mass centre (x forward, y left, z up), as for the plant and the footprint.
BASE_FRAME = "base_link"
#: The wheel centres FL, FR, RL, RR, turned by their steering angles.
WHEEL_FRAMES = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")

# -- statuses on /diagnostics ---------------------------------------------------------------------
#: The sim's run state (``run_state``, ``sim_time_s``, ... ; docs/ARCHITECTURE.md, "Run state").
SIM_RUN_STATUS = "fdwev_sim: run"
PLANNER_STATUS = "fdwev_planner: plan"
PREVIEW_STATUS = "fdwev_preview: input"
TRACKER_STATUS = "fdwev_tracker: input"
CHASSIS_STATUS = "fdwev_chassis: allocation"
RECORDER_STATUS = "fdwev_recorder: bag"
#: The key of SIM_RUN_STATUS that names the run (the sim's ``run_id`` parameter): whoever judges
#: a run reads only the statuses of its own, not those of an earlier graph still in flight in the
#: domain.
RUN_ID_KEY = "run_id"
#: Names the file descriptor of a node process's start gate (set by the launcher's fork server,
#: :mod:`fdwev_tools.fork_server`): the process waits there before it joins the graph
#: (:func:`fdwev_node.runtime.wait_for_start_gate`).
START_GATE_FD_ENV = "FDWEV_START_GATE_FD"


@dataclass(frozen=True)
class Topic:
    """One topic: its name (relative unless ROS fixes it), type ``pkg/msg/Type``, QoS class and
    the nodes that publish and subscribe to it (the recorder, which subscribes to every topic,
    is not listed)."""

    name: str
    type: str
    qos: QosClass
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...] = ()


# -- topics ---------------------------------------------------------------------------------------
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", QosClass.STREAM, (SIM_NODE,), SIM_TIME_NODES)
DIAGNOSTICS = Topic(
    "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QosClass.STREAM, GRAPH_NODES, (SUPERVISOR_NODE,)
)
PATH = Topic("planning/path", "nav_msgs/msg/Path", QosClass.LATCHED, (PLANNER_NODE,))
TRAJECTORY = Topic(
    "planning/trajectory", "fdwev_msgs/msg/ReferenceTrajectory", QosClass.LATCHED, (PLANNER_NODE,),
    (PREVIEW_NODE, TRACKER_NODE),
)
OBSTACLES = Topic("planning/obstacles", "fdwev_msgs/msg/ObstacleArray", QosClass.LATCHED, (PLANNER_NODE,))
OBSTACLE_MARKERS = Topic(
    "planning/obstacle_markers", "visualization_msgs/msg/MarkerArray", QosClass.LATCHED, (PLANNER_NODE,)
)
#: TF (REP-105): map -> odom static (identity for this simulator), odom -> base_link and
#: base_link -> the wheel frames (steered) from the sim at each step; the QoS of tf2's broadcasters.
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", QosClass.STREAM, (SIM_NODE,))
TF_STATIC = Topic("/tf_static", "tf2_msgs/msg/TFMessage", QosClass.LATCHED, (SIM_NODE,))
#: Inputs from outside the graph: a new goal, a new obstacle set (the planner replans).
GOAL = Topic("planning/goal", "geometry_msgs/msg/PoseStamped", QosClass.STREAM, (), (PLANNER_NODE,))
OBSTACLE_UPDATES = Topic(
    "planning/obstacle_updates", "fdwev_msgs/msg/ObstacleArray", QosClass.STREAM, (), (PLANNER_NODE,)
)
#: The goal the planner's current plan drives to (the scenario's, or one from planning/goal): the
#: sim ends the run there.
ACTIVE_GOAL = Topic(
    "planning/active_goal", "geometry_msgs/msg/PoseStamped", QosClass.LATCHED, (PLANNER_NODE,), (SIM_NODE,)
)
#: The planner subscribes only on its first replan request (planner_node, replan_from_odometry).
ODOM = Topic(
    "vehicle/odom", "nav_msgs/msg/Odometry", QosClass.STREAM, (SIM_NODE,),
    (PREVIEW_NODE, TRACKER_NODE, CHASSIS_NODE, PLANNER_NODE),
)
IMU = Topic("vehicle/imu", "sensor_msgs/msg/Imu", QosClass.STREAM, (SIM_NODE,))
WHEEL_STATES = Topic(
    "vehicle/wheel_states", "fdwev_msgs/msg/WheelStates", QosClass.STREAM, (SIM_NODE,), (CHASSIS_NODE,)
)
PREVIEW = Topic(
    "control/preview", "fdwev_msgs/msg/PreviewState", QosClass.STREAM, (PREVIEW_NODE,), (TRACKER_NODE,)
)
STEERING_CMD = Topic(
    "control/steering_cmd", "fdwev_msgs/msg/SteeringCommand", QosClass.STREAM, (TRACKER_NODE,),
    (CHASSIS_NODE,),
)
CONTROL_STATUS = Topic("control/status", "fdwev_msgs/msg/ControllerStatus", QosClass.STREAM, (TRACKER_NODE,))
#: The chassis' steering mode, the graph's one source of it (the tracker models the mode it names).
STEERING_MODE = Topic(
    "chassis/steering_mode", "fdwev_msgs/msg/SteeringMode", QosClass.LATCHED, (CHASSIS_NODE,),
    (TRACKER_NODE,),
)
WHEEL_CMD = Topic(
    "chassis/wheel_cmd", "fdwev_msgs/msg/WheelCommand", QosClass.STREAM, (CHASSIS_NODE,), (SIM_NODE,)
)

#: Every topic of the graph.
TOPICS: tuple[Topic, ...] = (
    CLOCK, DIAGNOSTICS, TF, TF_STATIC, PATH, TRAJECTORY, OBSTACLES, OBSTACLE_MARKERS, GOAL,
    ACTIVE_GOAL, OBSTACLE_UPDATES, ODOM, IMU, WHEEL_STATES, PREVIEW, STEERING_CMD, CONTROL_STATUS,
    STEERING_MODE, WHEEL_CMD,
)
#: The absolute topics of one graph: a graph in a namespace remaps them into it.
GRAPH_WIDE_TOPICS = (CLOCK, DIAGNOSTICS, TF, TF_STATIC)
#: Topics every rclpy node has by itself; outside the contract.
PARAMETER_EVENTS = "/parameter_events"
ROSOUT = "/rosout"
ROS_BUILTIN_TOPICS = (PARAMETER_EVENTS, ROSOUT)
#: The lockstep sim starts once odometry has all its subscribers (docs/ARCHITECTURE.md).
START_GATE = ODOM


def resolve(name: str, namespace: str = "/") -> str:
    """The absolute name of ``name`` in ``namespace``, as rclpy resolves it (no remapping)."""
    if name.startswith("/"):
        return name
    if not namespace.startswith("/"):
        raise ValueError(f"namespace must be absolute (start with '/'), got {namespace!r}")
    return f"{namespace.rstrip('/')}/{name}"


def namespace_remaps(namespace: str) -> list[str]:
    """The ``--ros-args -r`` rules (``/clock:=/car1/clock``, ...) that move the graph-wide topics
    into ``namespace``, for every node of a graph there; none in the root namespace."""
    if resolve("x", namespace) == "/x":
        return []
    return [f"{t.name}:={resolve(t.name.lstrip('/'), namespace)}" for t in GRAPH_WIDE_TOPICS]


def graph_topic_name(name: str, namespace: str = "/") -> str:
    """The absolute name of the contract's topic ``name`` in a graph started in ``namespace``
    with :func:`namespace_remaps`: relative names and the graph-wide ones in the namespace."""
    return resolve(name.lstrip("/") if name in (t.name for t in GRAPH_WIDE_TOPICS) else name, namespace)


def topic_named(name: str, namespace: str = "/") -> Topic | None:
    """The contract's topic whose name resolves in ``namespace`` to the absolute ``name``, also a
    graph-wide one remapped into it (:func:`namespace_remaps`)."""
    names = {t: (resolve(t.name, namespace), graph_topic_name(t.name, namespace)) for t in TOPICS}
    return next((t for t in TOPICS if name in names[t]), None)


@dataclass(frozen=True)
class Endpoint:
    """A publisher or subscription as seen on a graph: the node, the absolute topic and type."""

    node: str
    topic: str
    type: str
    publishes: bool


def contract_deviations(endpoints: list[Endpoint], namespace: str = "/") -> list[str]:
    """One line per endpoint the contract does not have: an unknown topic, another type, or a
    node that the contract does not list for the topic. The recorder may subscribe to any
    contract topic; the topics of :data:`ROS_BUILTIN_TOPICS` are ignored."""
    problems = []
    for e in endpoints:
        if e.topic in ROS_BUILTIN_TOPICS:
            continue
        role = "publishes" if e.publishes else "subscribes to"
        topic = topic_named(e.topic, namespace)
        if topic is None:
            problems.append(f"{e.node} {role} {e.topic} [{e.type}], which is not in the graph contract")
            continue
        if e.type != topic.type:
            problems.append(f"{e.node} {role} {e.topic} as {e.type}; the contract says {topic.type}")
        listed = topic.publishers if e.publishes else topic.subscribers
        if e.node not in listed and not (e.node == RECORDER_NODE and not e.publishes):
            problems.append(f"{e.node} {role} {e.topic}; the contract lists {', '.join(listed) or 'no node'}")
    return problems
