"""``fdwev-launch``: start the whole graph for one scenario run, supervise it, end it cleanly.

ROS 2 launch is not available from PyPI, so this plain script does its job: it writes the run's
parameter file (``DIR/params.yaml``: the project's ``config/params.yaml`` plus this run's
overrides), starts sim, planner, preview, tracker, chassis and recorder as separate processes
(or, with ``--single-process``, as nodes of one process under one executor), and watches the
sim's run state on ``/diagnostics``.

Options beyond the run's choices: ``--controller`` takes every registered controller (the
built-ins and installed plugins, :func:`fdwev_control.tracker_node.controller_registry`);
``--set NODE.PARAM:=VALUE`` (repeatable) overrides one node parameter, the value read as YAML
like ROS's ``-p``; ``--plant-vehicle FILE`` gives the sim (the plant) another vehicle file than
the controllers (a model mismatch); ``--plant NAME`` selects the sim's plant (its ``plant``
parameter); ``--domain ID|auto`` runs the graph in another ROS domain (``auto``: one that no
other process on this host has claimed or has a participant in, printed). ``--namespace car1``
starts every node (and the recorder) in ``/car1`` with the
graph-wide topics (``/clock``, ``/diagnostics``, ``/tf``, ``/tf_static``) remapped into it
(:func:`fdwev_common.graph_contract.namespace_remaps`), so two graphs share one domain; the
params file's sections then carry the nodes' fully qualified names (``/car1/sim``), as rclpy
matches a section by ``/**`` or the node's fully qualified name only.

One graph per domain: before it starts its nodes the launcher listens for another graph in its
domain (a node of the graph's names, or a publisher on a lockstep topic) and refuses to start
(exit 2, naming the domain and the other node); until the sim's first step it keeps looking for a
second publisher on those topics. A planner that fails without any valid path (goal inside an
obstacle or unreachable, start outside the bounds) ends the run at once (exit 1, the planner's
reason from its /diagnostics status).

Exit status: 0 when the vehicle reaches the goal without a fault; 4 when it reaches it but some
node counted a fault on the way (run outcome ``goal_reached_degraded``: a chassis fallback, a
rejected or stale input, a rejected trajectory; the counts are printed); 1 on collision, timeout,
a planner failure or a failed start; 2 on bad arguments, refused before anything starts with one
line naming the argument or file, the field and the reason, or on another graph in the domain; 3
when a child process dies (its name and exit status are printed); 130 on Ctrl-C or SIGINT, also
when started in the background of a script (everything is stopped within 2 s, the bag keeps what
was recorded).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from fdwev_common import graph_contract as contract
from fdwev_common.config_files import ConfigError, read_yaml
from fdwev_common.run_outcome import fault_counts, run_outcome
from fdwev_common.scenario import load_scenario, scenario_path
from fdwev_common.vehicle_params import CONFIG_DIR, load_vehicle_params
from fdwev_tools.arguments import OneLineParser, output_folder_problem, positive_finite_problem
from fdwev_tools.dds_discovery import use_start_up_profile
from fdwev_tools.fork_server import ForkedProcess, ForkServer, die_with_parent
from fdwev_tools.ros_domain import DOMAIN_IDS

#: Warnings of the run set-up (the recorder left without a wait, ...), for the caller's logging.
LOG = logging.getLogger(__name__)

DEFAULT_PARAMS_FILE = CONFIG_DIR / "params.yaml"
#: Exit status by run outcome (fdwev_common.run_outcome.run_outcome).
FINAL_STATES = {"goal_reached": 0, "collision": 1, "timeout": 1, "goal_reached_degraded": 4}
#: Wall time the launcher listens for another graph in its domain before it starts its own, when
#: another process on this host (or, beyond localhost discovery, on the network) may be in it [s].
FOREIGN_GRAPH_DISCOVERY_S = 4.0  # discovery of another process takes seconds on a loaded machine
#: How often the launcher looks for a second publisher on its lockstep topics until the run starts [s].
GRAPH_CHECK_PERIOD_S = 0.25
#: Wall time between two looks of :meth:`GraphRun.poll` at a composed run [s]: in between, the
#: executor runs the graph's callbacks in its own loop, without a Python round per callback.
POLL_PERIOD_COMPOSED_S = 0.02
#: The same for a run of one process per node (the launcher's own callbacks only) [s].
POLL_PERIOD_SEPARATE_S = 0.05
#: The topics only this graph's nodes may publish: another publisher on one is another graph (or
#: a tool) that would feed this graph's lockstep with its own messages.
LOCKSTEP_TOPICS = (
    contract.CLOCK, contract.ODOM, contract.IMU, contract.WHEEL_STATES, contract.TRAJECTORY,
    contract.PREVIEW, contract.STEERING_CMD, contract.WHEEL_CMD,
)
STOP_GRACE_S = 1.5
#: The fork server's log in a run's logs folder, and its name where it is reported as a child.
FORK_SERVER_LOG = "fork_server.log"
FORK_SERVER_NAME = "fork server"
#: How long the fork server may take to end once its node processes have [s].
FORK_SERVER_STOP_S = 0.5
#: After a normal end, how long the recorder may take to write and close its bag [s].
RECORDER_CLOSE_S = 10.0


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: its ROS name, its module (with main()) and its node class."""

    name: str
    module: str
    node_class: str


GRAPH: tuple[NodeSpec, ...] = (
    NodeSpec(contract.RECORDER_NODE, "fdwev_tools.recorder_node", "RecorderNode"),
    NodeSpec(contract.PLANNER_NODE, "fdwev_planning.planner_node", "PlannerNode"),
    NodeSpec(contract.PREVIEW_NODE, "fdwev_control.preview_node", "PreviewNode"),
    NodeSpec(contract.TRACKER_NODE, "fdwev_control.tracker_node", "TrackerNode"),
    NodeSpec(contract.CHASSIS_NODE, "fdwev_control.chassis_node", "ChassisNode"),
    NodeSpec(contract.SIM_NODE, "fdwev_sim.sim_node", "SimNode"),
)
#: With one process per node, the order in which the fork server imports the node modules and
#: forks the processes (each once its module is imported; fdwev_tools.fork_server): the sim first,
#: whose module brings numba and its registries (the tracker's MPC needs them too); the planner,
#: whose module brings SciPy's interpolation and OSQP (the MPC imports OSQP too); the tracker,
#: which takes longest to get ready (it imports and builds its controllers); the recorder, which
#: the nodes of the first step wait for (they wait until it reads their topics:
#: fdwev_node.reader_gate); the lightest last.
FORK_ORDER = (contract.SIM_NODE, contract.PLANNER_NODE, contract.TRACKER_NODE, contract.RECORDER_NODE,
              contract.CHASSIS_NODE, contract.PREVIEW_NODE)


#: Parameters the launcher sets from its own options: ``--set`` leaves them to the option.
OPTION_OF_PARAMETER: dict[tuple[str, str], str] = {
    ("sim", "scenario"): "--scenario",
    ("planner", "scenario"): "--scenario",
    ("planner", "set_speed_kmh"): "--speed-kmh",
    ("tracker", "controller"): "--controller",
    ("sim", "mode"): "--realtime",
    ("recorder", "bag_path"): "--out",
    ("sim", "vehicle_file"): "--plant-vehicle",
    ("sim", "plant"): "--plant",
    ("sim", contract.RUN_ID_KEY): "run identifier (a new one for each run)",
}


def run_name(controller: str, speed_kmh: float) -> str:
    """Runs are named ``<controller>_<speed>kmh``; the report reads the speed back from it."""
    return f"{controller}_{speed_kmh:g}kmh"


def start_nodes(record: bool) -> tuple[str, ...]:
    """The nodes the lockstep sim waits for (on ``vehicle/odom``) before its first step: the
    contract's odometry subscribers but the planner (it subscribes only on a replan request),
    and the recorder when the run is recorded."""
    nodes = tuple(n for n in contract.START_GATE.subscribers if n != contract.PLANNER_NODE)
    return (*nodes, contract.RECORDER_NODE) if record else nodes


#: The nodes that take part in a lockstep step: the sim and the nodes it waits for but the recorder.
FIRST_STEP_NODES = (contract.SIM_NODE, *start_nodes(record=False))
#: The recorder's parameters that choose the topics it records.
RECORDER_TOPIC_CHOICES = ("topics", "exclude_topics", "record_discovered_topics")


def recorder_leaves_out(recorder: dict[str, Any], namespace: str) -> list[str]:
    """The stream topics of :data:`FIRST_STEP_NODES` in a graph in ``namespace`` that a recorder
    with the parameters ``recorder`` does not record: those its ``exclude_topics`` names, or all
    not in its ``topics`` when ``record_discovered_topics`` is false."""
    if not any(key in recorder for key in RECORDER_TOPIC_CHOICES):
        return []  # the recorder's defaults record every topic of the contract
    from fdwev_tools.recorder_node import PARAM_SPECS  # its defaults; imported only here

    values = {**{spec.name: spec.default for spec in PARAM_SPECS}, **recorder}
    # As the recorder resolves them: in its namespace, the graph-wide topics remapped into it.
    wanted = {contract.graph_topic_name(t, namespace) for t in values["topics"]}
    excluded = {contract.graph_topic_name(t, namespace) for t in values["exclude_topics"]}
    published = [contract.graph_topic_name(t.name, namespace) for t in contract.TOPICS
                 if t.qos is contract.QosClass.STREAM and set(t.publishers) & set(FIRST_STEP_NODES)]
    return [t for t in published
            if t in excluded or (t not in wanted and not values["record_discovered_topics"])]


def write_run_params(
    base_file: Path,
    out_file: Path,
    scenario: str,
    controller: str,
    speed_kmh: float,
    realtime: bool,
    bag_path: Path | None,
    parameter_overrides: dict[str, dict[str, Any]] | None = None,
    namespace: str = "/",
    run_id: str = "",
) -> dict[str, dict[str, Any]]:
    """This run's parameter file: the base file with the run's choices, then
    ``parameter_overrides`` (node -> parameter -> value), laid over it; a node's section is
    named by its fully qualified name in ``namespace`` (``sim`` in the root namespace).
    ``run_id``: the sim's, which names the run in its run status (:class:`RunWatcher`).

    Every node with a model of the road reads the scenario itself (its road adhesion: the
    plant's, the MPC's lateral-acceleration bound, the chassis' friction circle).
    """
    with open(base_file, encoding="utf-8") as f:
        base = yaml.safe_load(f) or {}
    overrides: dict[str, dict[str, Any]] = {
        "/**": {"use_sim_time": True},
        "sim": {
            "scenario": scenario,
            "mode": "realtime" if realtime else "lockstep",
            # These nodes of this graph must see the first odometry sample (not a count: an outside
            # listener must not start the run early).
            "start_nodes": list(start_nodes(bag_path is not None)),
            # The launcher's run watcher sees the run from its first status on.
            "start_status_reader": contract.SUPERVISOR_NODE,
            "use_sim_time": False,  # the sim is the clock
            contract.RUN_ID_KEY: run_id,
        },
        "planner": {"scenario": scenario, "set_speed_kmh": float(speed_kmh)},
        "tracker": {"controller": controller, "scenario": scenario},
        "chassis": {"scenario": scenario},
    }
    if bag_path is not None:
        overrides["recorder"] = {"bag_path": str(bag_path)}
        recorder_sections = ("/**", contract.RECORDER_NODE, f"/{contract.RECORDER_NODE}",
                             node_section(contract.RECORDER_NODE, namespace))
        recorder = {key: value for section in dict.fromkeys(recorder_sections)
                    for key, value in (base.get(section) or {}).get("ros__parameters", {}).items()}
        recorder.update((parameter_overrides or {}).get(contract.RECORDER_NODE, {}))
        if left_out := recorder_leaves_out(recorder, namespace):
            LOG.warning(f"the recorder's parameters leave out {', '.join(left_out)}: the nodes of "
                        "the first step do not wait for the recorder, and the first messages of a "
                        "topic it records may be missing")
        else:
            # They wait for it on every stream topic they publish, so the bag holds each from the
            # first step (fdwev_node.reader_gate).
            for node in FIRST_STEP_NODES:
                overrides.setdefault(node, {})["start_reader"] = contract.RECORDER_NODE
    params: dict[str, dict[str, Any]] = {}
    for node in {*base, *overrides, *(parameter_overrides or {})}:
        section = dict((base.get(node) or {}).get("ros__parameters", {}))
        section.update(overrides.get(node, {}))
        section.update((parameter_overrides or {}).get(node, {}))
        params[node if node == "/**" else node_section(node, namespace)] = {"ros__parameters": section}
    out_file.parent.mkdir(parents=True, exist_ok=True)
    with open(out_file, "w", encoding="utf-8") as f:
        yaml.safe_dump(params, f, sort_keys=True)
    return params


def node_section(node: str, namespace: str) -> str:
    """The params-file section of ``node`` in the absolute ``namespace``: rclpy matches ``/**``
    or the node's fully qualified name (a leading '/' optional), no pattern of the name alone."""
    return node if namespace == "/" else contract.resolve(node, namespace)


def resolve_namespace(text: str) -> str:
    """``car1`` or ``/car1`` -> ``/car1`` (``""`` -> ``/``); ValueError with rclpy's reason for
    a name that is no ROS namespace."""
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace

    namespace = "/" + text.strip("/") if text.strip("/") else "/"
    try:
        validate_namespace(namespace)
    except InvalidNamespaceException as exc:
        raise ValueError(f"{text!r} is no ROS namespace: {str(exc).splitlines()[0].rstrip(':')}") from None
    return namespace


def namespace_arguments(namespace: str) -> list[str]:
    """The ``--ros-args`` of every process of a graph in ``namespace``: the namespace and the
    remaps of the graph-wide topics into it (``/clock`` above all: two lockstep sims on one
    ``/clock`` would break each other's sim time)."""
    if namespace == "/":
        return []
    rules = [f"__ns:={namespace}", *contract.namespace_remaps(namespace)]
    return [arg for rule in rules for arg in ("-r", rule)]


class RunWatcher:
    """Follows the sim's run status (graph_contract.SIM_RUN_STATUS) on /diagnostics: only the one
    that names ``run_id`` (graph_contract.RUN_ID_KEY). A status of another run's sim (a graph
    started before in the domain, whose messages may still be in flight) neither ends this run,
    nor places what a caller does mid-run, nor adds to its fault counts. (The other nodes'
    statuses carry no run id: a second graph in the domain and namespace is refused at the start.)"""

    def __init__(self, node: Any, run_id: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.run_id = run_id
        self.state = "waiting"
        self.values: dict[str, str] = {}
        #: The planner's reason when it has failed without a valid path: the car has nothing to follow.
        self.planning_failure: str | None = None
        #: The graph's fault counters (fdwev_common.run_outcome.FAULT_COUNTERS), highest value seen.
        self.faults: dict[str, int] = {}
        self.last_print = 0.0
        node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS.name, self._on_diagnostics, 50)

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == contract.SIM_RUN_STATUS and values.get(contract.RUN_ID_KEY) != self.run_id:
                continue  # another run's sim: neither its state nor its fault counts are this run's
            with contextlib.suppress(ValueError):  # a foreign node's non-numeric value
                fault_counts(status.name, values, self.faults)
            if status.name == contract.SIM_RUN_STATUS:
                self.values = values
                self.state = self.values.get("run_state", self.state)
            elif status.name == contract.PLANNER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                if values.get("have_valid_path") == "False" and "reason" in values:
                    self.planning_failure = values["reason"]

    def fault_summary(self) -> str:
        """The non-zero fault counters, e.g. ``chassis.fallback_episodes 1``; "" without any."""
        return ", ".join(f"{name} {n}" for name, n in sorted(self.faults.items()) if n)

    def progress(self) -> str:
        v = self.values
        return (
            f"{self.state}: sim {float(v.get('sim_time_s', 0.0)):6.1f} s, "
            f"real-time factor {float(v.get('real_time_factor', 0.0)):5.1f}, "
            f"min clearance {float(v.get('min_clearance_m', float('nan'))):5.2f} m"
        )


class Supervisor:
    """The node processes of one run: start, watch, stop (SIGINT, then SIGKILL after a grace).

    The processes are forked by one :class:`fdwev_tools.fork_server.ForkServer`, which imports
    the run's node modules once (``modules``). Each waits at a start gate
    (:func:`fdwev_node.runtime.wait_for_start_gate`) before it joins the graph, until
    :meth:`open_gates` sends it the run's domain; :meth:`close_gates` (a refused run) ends it
    without a node.
    """

    def __init__(self, log_dir: Path, modules: list[str], ros_arguments: list[str] | None = None) -> None:
        self.log_dir = log_dir
        self.modules = modules
        self.ros_arguments = ros_arguments or []
        self.children: list[tuple[str, ForkedProcess]] = []
        self._gates: list[int] = []
        self._server: ForkServer | None = None
        self._opened = False

    def start_server(self) -> None:
        """Start the fork server (it imports the node modules as it forks their processes, or
        ahead while it waits), if it is not running."""
        if self._server is None:
            self._server = ForkServer(
                self.modules, str(self.log_path(FORK_SERVER_NAME)), dict(os.environ),
                functools.partial(die_with_parent, os.getpid()),
            )

    def start(self, spec: NodeSpec, params_file: Path) -> None:
        self.start_server()
        assert self._server is not None
        argv = ["--ros-args", "-r", f"__node:={spec.name}", *self.ros_arguments,
                "--params-file", str(params_file)]
        gate, write_end = os.pipe()
        self._gates.append(write_end)
        try:
            with open(self.log_path(spec.name), "wb") as log:
                proc = self._server.fork(spec.name, spec.module, argv, log.fileno(), gate)
        finally:
            os.close(gate)
        self.children.append((spec.name, proc))

    def fork_times(self) -> tuple[float | None, dict[str, float]]:
        """When the fork server was started and when it forked each node process so far
        (``time.monotonic()``; None and nothing without a server); a fork follows the server's
        import of that node's module (and of those before it)."""
        if self._server is None:
            return None, {}
        self._server.read(0.0)
        return self._server.started_at, dict(self._server.forked_at)

    def log_path(self, name: str) -> Path:
        """The log of node process ``name``, or of the fork server (FORK_SERVER_NAME)."""
        return self.log_dir / (FORK_SERVER_LOG if name == FORK_SERVER_NAME else f"{name}.log")

    def open_gates(self, domain_id: int) -> None:
        """Let every gated child join the graph, in ``domain_id``."""
        for write_end in self._gates:
            with contextlib.suppress(OSError):  # a child that died already: dead_child reports it
                os.write(write_end, f"{domain_id}\n".encode())
            os.close(write_end)
        self._gates = []
        self._opened = True
        if self._server is not None:
            self._server.end_requests()

    def close_gates(self) -> None:
        """The run is refused: every child still at its gate ends without a node."""
        for write_end in self._gates:
            os.close(write_end)
        self._gates = []

    def dead_child(self) -> tuple[str, int] | None:
        """The first node process that has ended (its name, exit status), or the fork server
        when it has ended (its nodes end with it, and it can no longer report them)."""
        server_ended = self._server is not None and self._server.process.poll() is not None
        for name, proc in self.children:
            code = proc.poll()
            if code is not None and (proc.reported or not server_ended):
                return name, code
        if server_ended:
            return FORK_SERVER_NAME, self._server.process.returncode
        return None

    def stop_all(self, recorder_grace_s: float = STOP_GRACE_S) -> None:
        """Stop every child: the graph first (within 0.9 s), then the recorder, so that it still
        takes the graph's last messages (the final run state among them) and closes its bag.

        ``recorder_grace_s`` bounds the whole stop: the 1.5 s default keeps Ctrl-C within 2 s;
        after a normal end the recorder is given longer to write what it holds.
        """
        self.close_gates()
        if self._server is None:
            return
        if not self._opened:
            # A refused run: no node joined the graph. The server goes at once (it may still be
            # importing), the children it forked end at their closed gates or by their parent-death
            # signal.
            self._server.kill()
            return
        graph = [proc for name, proc in self.children if name != "recorder"]
        recorder = [proc for name, proc in self.children if name == "recorder"]
        deadline = time.monotonic() + max(recorder_grace_s, STOP_GRACE_S)
        self._interrupt_and_wait(graph, time.monotonic() + 0.6 * STOP_GRACE_S)
        self._interrupt_and_wait(recorder, deadline)
        for proc in graph + recorder:
            if proc.poll() is None and (pid := proc.known_pid()) is not None:
                _signal_node(pid, signal.SIGKILL)
        # Ends once its children have; killed (and with it, by their parent-death signal, any
        # child it had not forked or reported yet) if it lingers.
        self._server.stop(timeout_s=FORK_SERVER_STOP_S)

    @staticmethod
    def _interrupt_and_wait(procs: list[ForkedProcess], deadline: float) -> None:
        for proc in procs:
            if proc.poll() is None and (pid := proc.known_pid()) is not None:
                _signal_node(pid, signal.SIGINT)
        for proc in procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))


def _signal_node(pid: int, signum: int) -> None:
    """Signal a node process's group, or the process alone before it has made its group (the
    fork server reports a pid before the child's ``setsid``)."""
    try:
        os.killpg(pid, signum)
    except ProcessLookupError:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signum)
    except PermissionError:
        pass


def _init_rclpy(params_file: Path, ros_arguments: list[str], domain_id: int | None) -> Any:
    import rclpy
    from rclpy.context import Context

    context = Context()
    args = ["fdwev-launch", "--ros-args", *ros_arguments, "--params-file", str(params_file)]
    rclpy.init(args=args, context=context, domain_id=domain_id)
    return context


def _load_node_class(spec: NodeSpec) -> Callable[..., Any]:
    return getattr(importlib.import_module(spec.module), spec.node_class)


#: How a node whose name discovery has not brought yet is shown.
_UNKNOWN_NODE = "(name not discovered yet)"


def _node_label(name: str, namespace: str) -> str:
    """The node's full name; rmw reports ``_NODE_NAME_UNKNOWN_`` until discovery has it."""
    if not namespace.startswith("/"):
        return _UNKNOWN_NODE
    return contract.resolve(name, namespace)


class ForeignGraphError(ValueError):
    """Another graph (or a publisher on this graph's lockstep topics) is in the run's domain."""


@dataclass
class RunResult:
    exit_code: int
    state: str
    message: str
    wall_time_s: float
    values: dict[str, str]


class GraphRun:
    """One run of the graph: start it, poll it until it ends, stop it.

    ``run_graph`` drives it to the end; tests use it directly to act on a live graph (a
    parameter swap mid-run) through ``self.node``, which spins in the run's executor.
    """

    def __init__(
        self,
        scenario: str,
        controller: str,
        speed_kmh: float,
        out_dir: Path,
        *,
        params_file: Path = DEFAULT_PARAMS_FILE,
        single_process: bool = False,
        realtime: bool = False,
        record: bool = True,
        wall_timeout_s: float | None = None,
        name: str | None = None,
        quiet: bool = False,
        parameter_overrides: dict[str, dict[str, Any]] | None = None,
        namespace: str = "/",
        domain_id: int | None = None,
        declaration_checks: Callable[[], None] | None = None,
    ) -> None:
        """``namespace``: the graph's (``--namespace``; composed nodes get it from the run's
        context, like the remaps of the graph-wide topics). ``domain_id``: the ROS domain of the
        run (default: ROS_DOMAIN_ID's). ``quiet``: composed nodes log
        warnings and errors only (their INFO lines would run through the caller's console;
        separate processes log to ``<run>.logs/`` anyway).
        ``parameter_overrides``: node -> parameter -> value, laid over the run's parameters.
        ``declaration_checks``: checks of the caller's arguments that import node modules (the
        launcher's against the nodes' declared parameters), raising ValueError; with one process
        per node they run while the fork server imports the same modules, before any node process
        is forked.

        Raises ValueError (a ConfigError naming the file and field) for a bad scenario or
        vehicle file, and ForeignGraphError for another graph in the domain, before anything
        starts."""
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.task import Future

        from fdwev_node.runtime import make_executor

        #: Where the start-up's wall time went: (what was done, ``time.monotonic()`` when it was
        #: done), in order; the first step follows the last (``scripts/bench_startup`` prints them).
        self.start_up: list[tuple[str, float]] = []
        scen = load_scenario(scenario)  # fail early, naming the file and field
        self.namespace = resolve_namespace(namespace)
        ros_arguments = namespace_arguments(self.namespace)
        self.name = name or run_name(controller, speed_kmh)
        if Path(self.name).name != self.name or self.name in (".", ".."):
            raise ValueError(f"run name {self.name!r} (from the controller and speed, or given) is "
                             "no file name: a controller name has no '/'")
        self.out_dir = out_dir
        out_dir.mkdir(parents=True, exist_ok=True)
        self.bag_path = out_dir / self.name if record else None
        if self.bag_path is not None and self.bag_path.exists():
            raise FileExistsError(f"{self.bag_path} exists: choose another --out or remove it")
        self.params_path = out_dir / f"{self.name}.params.yaml"
        #: Names this run in the sim's run status (graph_contract.RUN_ID_KEY): unique on every host.
        self.run_id = uuid.uuid4().hex
        self.single_process = single_process
        self.timeout_s = wall_timeout_s if wall_timeout_s is not None else max(120.0, 4.0 * scen.time_limit_s)
        specs = [spec for spec in GRAPH if record or spec.name != "recorder"]
        forked = sorted(specs, key=lambda spec: FORK_ORDER.index(spec.name))
        self.log_dir = out_dir / f"{self.name}.logs"
        use_start_up_profile()  # before this process's participant and its children (dds_discovery)
        self.supervisor = Supervisor(self.log_dir, [spec.module for spec in forked], ros_arguments)
        self._nodes: list[Any] = []
        self.context = None
        #: Whether this run made the logs folder (a refusal removes only its own).
        self._made_log_dir = False
        #: Whether this run created its params file (a refusal removes only its own).
        self._wrote_params = False
        try:
            if not single_process:
                # The fork server imports the node modules now, and its node processes wait at their
                # start gates before they join the graph: the imports overlap the checks below,
                # which a refusal ends without a node.
                self._made_log_dir = not self.log_dir.exists()
                self.log_dir.mkdir(exist_ok=True)
                self.supervisor.start_server()
            self._mark("scenario loaded, fork server started" if not single_process else "scenario loaded")
            if declaration_checks is not None:
                declaration_checks()
                self._mark("argument checks")
            self._wrote_params = not self.params_path.exists()
            params = write_run_params(
                params_file, self.params_path, str(scenario_path(scenario)), controller, speed_kmh,
                realtime, self.bag_path, parameter_overrides, self.namespace, self.run_id,
            )
            self._mark("parameters file written")
            if not single_process:
                for spec in forked:
                    self.supervisor.start(spec, self.params_path)
                self._mark("node processes asked of the fork server (it forks each once its module is "
                           "imported)")
            for vehicle_file in {p["ros__parameters"].get("vehicle_file") or None for p in params.values()}:
                load_vehicle_params(vehicle_file)  # every node's vehicle file, checked before the start
            check_steering_mode(params)
            self._mark("vehicle files and steering mode checked")
            self.context = _init_rclpy(self.params_path, ros_arguments, domain_id)
            self.domain_id = self.context.get_domain_id()
            self.executor = make_executor(self.context)
            # The launcher's node needs no sim time (it reads the run status): no /clock callback.
            on_wall_time = [Parameter("use_sim_time", value=False)]
            self.node = Node(contract.SUPERVISOR_NODE, context=self.context, parameter_overrides=on_wall_time)
            self.watcher = RunWatcher(self.node, self.run_id)
            self.executor.add_node(self.node)
            self._poll_period_s = POLL_PERIOD_COMPOSED_S if single_process else POLL_PERIOD_SEPARATE_S
            self._poll_tick: Future = Future()
            self.node.create_timer(self._poll_period_s, self._on_poll_tick,
                                   clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._next_graph_check = 0.0
            self._mark("ROS context, executor and the launcher's node")
            if (foreign := self._foreign_graph()) is not None:
                raise ForeignGraphError(self._foreign_message(foreign))
            self._mark("looked for another graph in the domain")
        except BaseException:
            self._refuse_start()
            raise
        self.started = time.monotonic()
        self.supervisor.open_gates(self.domain_id)
        if not single_process:
            self._mark("start gates opened")
        for spec in specs:
            if single_process:
                if quiet:
                    import rclpy.logging

                    rclpy.logging.set_logger_level(spec.name, rclpy.logging.LoggingSeverity.WARN)
                node_class = _load_node_class(spec)
                self._mark(f"{spec.name}: import {spec.module}")
                node = node_class(context=self.context)
                self._mark(f"{spec.name}: node constructed")
                self._nodes.append(node)
                self.executor.add_node(node)

    def _mark(self, done: str) -> None:
        self.start_up.append((done, time.monotonic()))

    def _refuse_start(self) -> None:
        """Before the start: end the gated node processes (none joined the graph), remove the logs
        folder and the params file this run created, and this process's ROS context."""
        if hasattr(self, "node"):
            self.stop()
        else:
            self.supervisor.stop_all()
            if hasattr(self, "executor"):
                self.executor.shutdown()
            if self.context is not None:
                import rclpy

                with contextlib.suppress(Exception):
                    rclpy.shutdown(context=self.context)
        if self._made_log_dir:
            shutil.rmtree(self.log_dir, ignore_errors=True)
        if self._wrote_params:
            self.params_path.unlink(missing_ok=True)

    def _foreign_graph(self) -> str | None:
        """Another graph's node in this run's domain and namespace, or a publisher on one of its
        lockstep topics ("node 'NAME' (publishes TOPIC)"), or None; listened for up to
        FOREIGN_GRAPH_DISCOVERY_S, unless no other process on this host is in the domain and
        discovery stays on this host."""
        from fdwev_tools.ros_domain import other_participant_ports

        localhost = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "LOCALHOST"
        if localhost and not other_participant_ports(self.domain_id):
            return None
        namespace = self.node.get_namespace()
        deadline = time.monotonic() + FOREIGN_GRAPH_DISCOVERY_S
        unnamed = None  # a publisher whose node's name is not discovered yet: wait for the name
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            for name, node_namespace in self.node.get_node_names_and_namespaces():
                if node_namespace == namespace and name in contract.GRAPH_NODES:
                    return f"node '{contract.resolve(name, namespace)}'"
            if (publisher := self._second_publisher(allowed=0)) is not None:
                if _UNKNOWN_NODE not in publisher:
                    return publisher
                unnamed = publisher
        return unnamed

    def _second_publisher(self, allowed: int = 1) -> str | None:
        """A publisher on a lockstep topic beyond ``allowed`` ones (this graph's own)."""
        namespace = self.node.get_namespace()
        for topic in LOCKSTEP_TOPICS:
            name = contract.resolve(topic.name, namespace)
            infos = self.node.get_publishers_info_by_topic(name)
            if len(infos) > allowed:
                others = sorted({_node_label(i.node_name, i.node_namespace) for i in infos})
                # Name one that is not this graph's publisher of the topic, where there is one.
                foreign = [o for o in others if o.rsplit("/", 1)[-1] not in topic.publishers] or others
                return f"node '{foreign[0]}' (publishes {name}; its publishers: {', '.join(others)})"
        return None

    def _foreign_message(self, found: str) -> str:
        return (
            f"ROS domain {self.domain_id} already has another graph: {found}; not starting a "
            "second one, whose lockstep messages would mix with it (stop it, or choose another "
            "domain: --domain ID or --domain auto)"
        )

    def poll(self) -> RunResult | None:
        """Run the graph's callbacks until the next poll tick (a POLL_PERIOD_*_S timer; at most
        twice that); the run's result once it has ended, else None (:meth:`current_result`)."""
        from rclpy.task import Future  # rclpy is imported where a run starts, not with the module

        # The tick's timer ends the spin; the timeout is a backstop only.
        self.executor.spin_until_future_complete(self._poll_tick, timeout_sec=2 * self._poll_period_s)
        self._poll_tick = Future()
        return self.current_result()

    def current_result(self) -> RunResult | None:
        """The run's result from what the launcher holds now (the run status, the node processes,
        the wall clock), or None while it goes on."""
        now = time.monotonic()
        elapsed = now - self.started
        values = dict(self.watcher.values)
        if self.watcher.state in FINAL_STATES:
            state = run_outcome(self.watcher.state, self.watcher.faults)
            message = self.watcher.progress()
            if faults := self.watcher.fault_summary():
                message += f"; faults: {faults}"
            return RunResult(FINAL_STATES[state], state, message, elapsed, values)
        if self.watcher.planning_failure is not None:
            message = f"the planner found no path: {self.watcher.planning_failure}"
            return RunResult(1, "planning_failed", message, elapsed, values)
        # Before the first step: a second publisher on a lockstep topic is another graph that
        # discovery found late. Once running, a foreign message is bad input the nodes reject.
        if self.watcher.state == "waiting" and now > self._next_graph_check:
            self._next_graph_check = now + GRAPH_CHECK_PERIOD_S
            if (second := self._second_publisher()) is not None:
                return RunResult(2, "foreign_graph", self._foreign_message(second), elapsed, values)
        if (dead := self.supervisor.dead_child()) is not None:
            child, code = dead
            log = self.supervisor.log_path(child)
            what = "the nodes' fork server" if child == FORK_SERVER_NAME else f"node process '{child}'"
            message = f"{what} exited with status {code} (log: {log})"
            return RunResult(3, "child_died", message, elapsed, values)
        if elapsed > self.timeout_s:
            message = f"no result within {self.timeout_s:g} s wall time"
            return RunResult(1, "wall_timeout", message, elapsed, values)
        return None

    def _on_poll_tick(self) -> None:
        """The poll timer: ends the spin of the poll under way (or the next one)."""
        if not self._poll_tick.done():
            self._poll_tick.set_result(None)

    @property
    def composed_nodes(self) -> tuple[Any, ...]:
        """The graph's nodes in this process (``single_process``; none with one process per node)."""
        return tuple(self._nodes)

    def stop(self, finished: bool = False) -> None:
        """Stop every node and process; safe to call twice.

        ``finished``: the run ended normally; the graph is idle, so the recorder first gets a
        moment to take what is in flight and then up to RECORDER_CLOSE_S to close the bag.
        Otherwise (Ctrl-C, failure) everything stops within about 2 s.
        """
        if finished or self._nodes:
            deadline = time.monotonic() + (0.5 if finished else 0.3)
            while time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.02)
        self.supervisor.stop_all(RECORDER_CLOSE_S if finished else STOP_GRACE_S)
        for node in reversed([self.node, *self._nodes]):
            with contextlib.suppress(Exception):
                self.executor.remove_node(node)
                node.destroy_node()
        self._nodes = []
        self.executor.shutdown()
        with contextlib.suppress(Exception):
            import rclpy

            rclpy.shutdown(context=self.context)


def run_graph(
    scenario: str,
    controller: str,
    speed_kmh: float,
    out_dir: Path,
    *,
    progress: Callable[[str], None] | None = None,
    **options: Any,
) -> RunResult:
    """Run one scenario to its end and return how it ended (options as for GraphRun)."""
    run = GraphRun(scenario, controller, speed_kmh, out_dir, **options)
    last_print = 0.0
    result: RunResult | None = None
    try:
        while (result := run.poll()) is None:
            if progress is not None and time.monotonic() - last_print > 1.0:
                progress(run.watcher.progress())
                last_print = time.monotonic()
    finally:
        run.stop(finished=result is not None and result.state in FINAL_STATES)
    return result


def _interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def parse_parameter_override(text: str) -> tuple[str, str, Any]:
    """``NODE.PARAM:=VALUE`` -> (node, parameter, value); the value is read as YAML, as ROS's
    ``-p`` reads it (``4`` int, ``0.5`` float, ``true`` bool, ``[1, 2]`` list, else a string)."""
    key, separator, raw = text.partition(":=")
    node, dot, parameter = key.partition(".")
    if not separator or not dot or not node or not parameter:
        raise ValueError("expected NODE.PARAM:=VALUE, e.g. chassis.steering_mode:=four_wheel")
    nodes = [spec.name for spec in GRAPH]
    if node not in nodes:
        raise ValueError(f"no node '{node}' in the graph (nodes: {', '.join(sorted(nodes))})")
    if (node, parameter) in OPTION_OF_PARAMETER:
        raise ValueError(f"{key} is set by the launcher's {OPTION_OF_PARAMETER[(node, parameter)]}")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ValueError(f"the value is not valid YAML ({str(exc).splitlines()[0]})") from exc
    if value is None or isinstance(value, dict):
        raise ValueError(f"no parameter value in {raw!r} (a number, bool, string or list)")
    return node, parameter, value


def _declared_parameters(node: str) -> dict[str, Any]:
    """The parameters ``node`` declares (name -> ParamSpec), read from its module."""
    module = importlib.import_module(next(spec.module for spec in GRAPH if spec.name == node))
    if node == "tracker":  # with the parameters of the installed controller plugins
        from fdwev_control.tracker_node import controller_registry

        specs = module.parameter_specs(controller_registry()[0])
    elif node == "sim":  # with the parameters of the installed plant plugins
        from fdwev_sim.sim_node import registered_plants

        specs = module.parameter_specs(registered_plants()[0])
    else:
        specs = module.parameter_specs() if hasattr(module, "parameter_specs") else module.PARAM_SPECS
    return {spec.name: spec for spec in specs}


def check_declared_parameter(node: str, parameter: str, value: Any) -> None:
    """Raise ValueError unless ``node`` declares ``parameter`` and would take ``value``: its type
    (as ROS checks it: ``1`` is no float) and its range or choices."""
    declared = _declared_parameters(node)
    if parameter not in declared:
        raise ValueError(f"node '{node}' has no parameter '{parameter}'")
    spec = declared[parameter]
    expected = list if isinstance(spec.default, (list, tuple)) else type(spec.default)
    if type(value) is not expected:
        hint = f" (write {value}.0)" if expected is float and type(value) is int else ""
        raise ValueError(f"{node}.{parameter} is a {expected.__name__}, got {value!r}{hint}")
    if problem := spec.validate(value):
        raise ValueError(f"{node}.{problem}")


def _node_values(params: dict[str, dict[str, Any]], node: str, specs: list[Any]) -> dict[str, Any]:
    """``node``'s parameter values in a run's params: the declared defaults, ``/**``, its section."""
    values = {spec.name: spec.default for spec in specs}
    for section in ("/**", node):
        values.update((params.get(section) or {}).get("ros__parameters", {}))
    return values


def check_steering_mode(params: dict[str, dict[str, Any]]) -> None:
    """Raise ValueError (one line) when the run's tracker controller cannot track the chassis'
    steering mode (``crab``; ``mpc.rear_steering: free`` without ``four_wheel``): the tracker
    would refuse the mode, the chassis its commands, and the run would not drive."""
    from fdwev_common.lateral_model import AxleSteering
    from fdwev_control import chassis_node, tracker_node
    from fdwev_node.parameters import loop_model_from

    registry = tracker_node.controller_registry()[0]
    tracker = _node_values(params, "tracker", tracker_node.parameter_specs(registry))
    chassis = _node_values(params, "chassis", chassis_node.parameter_specs())
    mode, name = chassis["steering_mode"], tracker["controller"]
    try:
        steering = AxleSteering(mode, chassis["four_wheel_ratio_min"], chassis["four_wheel_ratio_max"])
        model = loop_model_from(tracker)
        if (check := registry[name].check) is not None:  # the plugin's own check: no build
            config = tracker_node.controller_config(registry, name, model, tracker)
            if problem := check(model.vehicle, config, steering):
                raise ValueError(problem)
        else:
            controller = tracker_node.build_controller(registry, name, model, tracker)
            tracker_node.apply_steering(controller, steering)
    except ValueError as exc:
        problem = f"chassis.steering_mode '{mode}' cannot be tracked by controller '{name}': {exc}"
        raise ValueError(problem) from exc


def _checked_registered(kind: str, name: str, registry: dict[str, Any]) -> str:
    """``name`` when ``registry`` has it, else ValueError listing the registered ones (the node
    logs the plugins left out at its start)."""
    if name not in registry:
        names = ", ".join(sorted(registry))
        raise ValueError(f"'{name}' is not a registered {kind} (registered: {names})")
    return name


def _checked_controller(name: str) -> str:
    from fdwev_control.tracker_node import controller_registry

    return _checked_registered("controller", name, controller_registry()[0])


def _checked_plant(name: str) -> str:
    from fdwev_sim.sim_node import registered_plants

    return _checked_registered("plant", name, registered_plants()[0])


def _speed_problem(speed_kmh: float) -> str | None:
    """Why ``speed_kmh`` cannot be the planner's set speed, from the planner's declaration."""
    if problem := positive_finite_problem(speed_kmh):
        return problem
    return _declared_speed_problem(speed_kmh)


def _declared_speed_problem(speed_kmh: float) -> str | None:
    """Why the planner's declaration refuses ``speed_kmh`` as its set speed (imports the planner)."""
    from fdwev_planning.planner_node import parameter_specs

    declared = next(spec for spec in parameter_specs() if spec.name == "set_speed_kmh")
    problem = declared.validate(speed_kmh)
    return None if problem is None else f"planner.{problem}"


def _check_params_file(file: Path) -> None:
    """A ROS parameter file: a mapping of node names to ``ros__parameters`` mappings."""
    for node, section in read_yaml(file).items():
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters", {}), dict):
            raise ConfigError(file, str(node), "must be a mapping with a ros__parameters mapping")


def _checked_arguments(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> dict[str, dict[str, Any]]:
    """Refuse a bad argument (``parser.error``: one line, exit 2) before anything starts; the
    parameter overrides of ``--set``, ``--plant-vehicle`` and ``--plant``. What only the nodes'
    declarations can tell is checked by :func:`_declaration_checks`, as the run starts."""
    if args.speed_kmh is None:
        try:
            args.speed_kmh = load_scenario(args.scenario).set_speed_kmh
        except ValueError as exc:
            parser.error(f"--scenario: {exc}")
    if problem := positive_finite_problem(args.speed_kmh):
        parser.error(f"--speed-kmh: {problem}")
    try:
        resolve_namespace(args.namespace)
    except ValueError as exc:
        parser.error(f"--namespace: {exc}")
    if problem := positive_finite_problem(args.wall_timeout_s):
        parser.error(f"--wall-timeout-s: {problem}")
    checks: list[tuple[str, Callable[[], object]]] = [
        ("--params", lambda: _check_params_file(args.params)),
        ("--scenario", lambda: load_scenario(args.scenario)),
        ("--controller", lambda: _checked_controller(args.controller)),  # it names the run's files
    ]
    if args.plant_vehicle is not None:
        checks.append(("--plant-vehicle", lambda: load_vehicle_params(args.plant_vehicle)))
    if refusal := _first_refusal(checks):
        parser.error(refusal)
    overrides: dict[str, dict[str, Any]] = {}
    for text in args.set:
        try:
            node, parameter, value = parse_parameter_override(text)
        except ValueError as exc:
            parser.error(f"--set {text}: {exc}")
        overrides.setdefault(node, {})[parameter] = value
    if args.plant_vehicle is not None:
        overrides.setdefault("sim", {})["vehicle_file"] = str(args.plant_vehicle.resolve())
    if args.plant is not None:
        overrides.setdefault("sim", {})["plant"] = args.plant
    explicit_domain = args.domain not in (None, "auto")
    if explicit_domain and (not args.domain.isdigit() or int(args.domain) not in DOMAIN_IDS):
        ids = f"{DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1}"
        parser.error(f"--domain: expected auto or an id in {ids}, got {args.domain!r}")
    if problem := output_folder_problem(args.out):  # last: it creates the folder
        parser.error(f"--out {args.out}: {problem}")
    return overrides


def _declaration_checks(args: argparse.Namespace) -> Callable[[], None]:
    """The checks of ``--speed-kmh`` and ``--set`` against the nodes' declared parameters and of
    ``--plant`` against the plant registry (GraphRun's ``declaration_checks``): they import the
    node modules (the planner's SciPy and OSQP, the sim's numba), which a run with one process
    per node imports in its fork server at the same time. They come after the other arguments'
    checks and GraphRun's check for an existing bag, before the run's params file is written
    and any node process is forked. Each refusal is a ValueError naming the argument."""

    def check() -> None:
        if problem := _declared_speed_problem(args.speed_kmh):
            raise ValueError(f"--speed-kmh: {problem}")
        checks: list[tuple[str, Callable[[], object]]] = []
        if args.plant is not None:
            checks.append(("--plant", lambda: _checked_plant(args.plant)))
        for text in args.set:
            checks.append((f"--set {text}",
                           lambda text=text: check_declared_parameter(*parse_parameter_override(text))))
        if refusal := _first_refusal(checks):
            raise ValueError(refusal)

    return check


def _first_refusal(checks: list[tuple[str, Callable[[], object]]]) -> str | None:
    """``"OPTION: why"`` of the first check that raises ValueError, or None."""
    for option, check in checks:
        try:
            check()
        except ValueError as exc:
            return f"{option}: {exc}"
    return None


@contextlib.contextmanager
def _run_domain(parser: argparse.ArgumentParser, text: str | None) -> Iterator[int | None]:
    """The run's ROS domain from ``--domain``: None (ROS_DOMAIN_ID's), an id, or with ``auto`` a
    free one, claimed (locked) for the run and printed."""
    from fdwev_tools.ros_domain import claim_free_domain

    if text is None:
        yield None
        return
    if text != "auto":
        yield int(text)  # checked with the other arguments
        return
    try:
        domain, lock = claim_free_domain()
    except RuntimeError as exc:
        parser.error(f"--domain auto: {exc}")
    with lock:
        print(f"fdwev-launch: ROS domain {domain} (free on this host)", flush=True)
        yield domain


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="fdwev-launch", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="park", help="scenario name or YAML file")
    parser.add_argument("--controller", default="mpc",
                        help="a registered controller: cc, mpc or an installed plugin's name")
    parser.add_argument("--speed-kmh", type=float, default=None,
                        help="set speed V_set [km/h] (default: the scenario's set_speed_kmh)")
    parser.add_argument("--out", type=Path, default=Path("runs/launch"), help="output folder")
    parser.add_argument("--params", type=Path, default=DEFAULT_PARAMS_FILE, help="ROS params file")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM:=VALUE",
                        help="override a node parameter (repeatable), e.g. chassis.steering_mode:=four_wheel")
    parser.add_argument("--plant-vehicle", type=Path, default=None, metavar="FILE",
                        help="vehicle file of the sim (the plant) only; the controllers keep theirs")
    parser.add_argument("--plant", default=None, metavar="NAME", help="the sim's plant (its plant parameter)")
    parser.add_argument("--namespace", default="/", metavar="NS",
                        help="run the graph in this namespace (e.g. car1), its /clock, /diagnostics "
                        "and TF remapped into it: graphs in different namespaces share a domain")
    parser.add_argument("--single-process", action="store_true", help="all nodes in one process")
    parser.add_argument("--realtime", action="store_true", help="pace the sim to the wall clock")
    parser.add_argument("--no-record", action="store_true", help="do not start the recorder")
    parser.add_argument("--wall-timeout-s", type=float, default=None,
                        help="end the run after this wall time [s]")
    parser.add_argument("--domain", default=None, metavar="ID|auto",
                        help="ROS domain of the run (default: ROS_DOMAIN_ID's); auto: a domain no "
                        "other process on this host uses, printed")
    # Before the checks: a SIGINT ignored since the start (a plain `&` in a script) ends the run too.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM ends a run like Ctrl-C does
    args = parser.parse_args(argv)
    logging.basicConfig(format="fdwev-launch: %(message)s")  # the run set-up's warnings (LOG)

    def show(line: str) -> None:
        print(f"\r{line}", end="", flush=True)

    try:
        overrides = _checked_arguments(parser, args)
        with _run_domain(parser, args.domain) as domain_id:
            result = run_graph(
                args.scenario, args.controller, args.speed_kmh, args.out, params_file=args.params,
                single_process=args.single_process, realtime=args.realtime, record=not args.no_record,
                wall_timeout_s=args.wall_timeout_s, progress=show, parameter_overrides=overrides,
                namespace=args.namespace, domain_id=domain_id, declaration_checks=_declaration_checks(args),
            )
    except KeyboardInterrupt:
        print("\nfdwev-launch: interrupted; all nodes stopped", file=sys.stderr)
        return 130
    except (FileExistsError, ValueError) as exc:
        print(f"fdwev-launch: {exc}", file=sys.stderr)
        return 2
    print(f"\nfdwev-launch: {result.state}: {result.message} ({result.wall_time_s:.1f} s wall)")
    return result.exit_code


if __name__ == "__main__":
    raise SystemExit(main())
