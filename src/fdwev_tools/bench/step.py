"""Where a composed lockstep step's wall time goes (issue 16): every callback of the graph timed,
beside the floor its messages alone cost.

Run: ``scripts/bench_step [--controllers cc mpc] [--repeats N] [--floor-steps N]``.

1. **The message floor.** A graph of the contract's nodes in one process, on the nodes'
   executor (:func:`fdwev_node.runtime.make_executor`), whose callbacks only pass on CDR bytes
   serialised once before: per step the sim publishes clock, odometry, wheel states, IMU and TF;
   the preview answers the odometry, the tracker the preview with a command and a status, the
   chassis the command with a wheel command, which starts the sim's next step. The nodes have
   the graph's names, sim-time settings (every node of ``SIM_TIME_NODES`` runs rclpy's time
   source on ``/clock``) and per-step subscriptions (raw, as the graph's lockstep readers and
   recorder subscribe), the recorder's included, which keeps what it gets and writes nothing.
   Measured with and without the recorder's subscriptions. No node computes anything, so this
   is what the graph's messages cost on this machine, whatever the nodes do.
2. **The graph**, composed as ``scripts/demo`` runs it (the launcher's ``GraphRun``, the
   recorder included), with every subscription and timer callback timed from the first step to
   the end: calls and microseconds per step by node and topic, and what a step's wall time
   spends outside them (the executor and DDS). The run's real-time factor is printed with the
   timers, which add their own small cost to every callback.
3. **Budgets.** The wall time a step may take for each real-time factor issue 16 asks of the
   composed graph (control period / factor), beside the floor and the graph's own step.

Wall-clock figures depend on the machine's load (printed); the floor and the graph are measured
in the same process, one after the other, each ``--repeats`` times (median and range).
"""

from __future__ import annotations

import collections
import contextlib
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fdwev_common import graph_contract as contract
from fdwev_tools.arguments import OneLineParser
from fdwev_tools.bench.graph import TARGET_RTF, add_run_arguments

#: The topics every lockstep step carries, in the order the graph publishes them.
SIM_STEP_TOPICS = (contract.CLOCK, contract.ODOM, contract.WHEEL_STATES, contract.IMU, contract.TF)
STEP_TOPICS = (*SIM_STEP_TOPICS, contract.PREVIEW, contract.STEERING_CMD, contract.CONTROL_STATUS,
               contract.WHEEL_CMD)
#: Frames of a step's messages (docs/ARCHITECTURE.md, "The graph"): TF carries odom -> base_link
#: and base_link -> each wheel.
TF_TRANSFORMS = 1 + len(contract.WHEEL_FRAMES)
#: Wall time without a step after which the null graph counts as stalled [s].
STALL_S = 5.0


@dataclass
class CallbackTime:
    calls: int = 0
    seconds: float = 0.0


@contextlib.contextmanager
def timed_callbacks() -> Iterator[dict[str, CallbackTime]]:
    """Every subscription and timer callback of the nodes built inside the block, timed: the
    totals by ``node:topic`` (``node:timer <period>``), kept after the block."""
    import rclpy.node

    totals: dict[str, CallbackTime] = collections.defaultdict(CallbackTime)
    node_class = rclpy.node.Node
    create_subscription, create_timer = node_class.create_subscription, node_class.create_timer

    def timed(callback: Callable[..., Any], total: CallbackTime) -> Callable[..., Any]:
        clock = time.perf_counter

        def call(*args: Any) -> Any:
            start = clock()
            try:
                return callback(*args)
            finally:
                total.calls += 1
                total.seconds += clock() - start
        return call

    def subscription(self: Any, msg_type: Any, topic: str, callback: Callable, *args: Any,
                     **kwargs: Any) -> Any:
        total = totals[f"{self.get_name()}:{topic}"]
        return create_subscription(self, msg_type, topic, timed(callback, total), *args, **kwargs)

    def timer(self: Any, period: float, callback: Callable, *args: Any, **kwargs: Any) -> Any:
        total = totals[f"{self.get_name()}:timer {period:g} s"]
        return create_timer(self, period, timed(callback, total), *args, **kwargs)

    node_class.create_subscription, node_class.create_timer = subscription, timer
    try:
        yield totals
    finally:
        node_class.create_subscription, node_class.create_timer = create_subscription, create_timer


def step_payloads() -> dict[str, bytes]:
    """The CDR bytes of one message of each per-step topic: the message type's defaults with the
    step's frames (and TF's transforms), so of the size the graph sends."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message

    from fdwev_node.topics import message_class

    payloads = {}
    for topic in STEP_TOPICS:
        msg = message_class(topic.type)()
        if hasattr(msg, "header"):
            msg.header.frame_id = contract.ODOM_FRAME if topic is contract.ODOM else contract.BASE_FRAME
        if topic is contract.ODOM:
            msg.child_frame_id = contract.BASE_FRAME
        if topic is contract.TF:
            msg.transforms = [TransformStamped() for _ in range(TF_TRANSFORMS)]
        payloads[topic.name] = serialize_message(msg)
    return payloads


def message_floor(steps: int, with_recorder: bool, match_timeout_s: float = 10.0) -> float:
    """Wall time of one step [s] of the null graph (module docstring, 1.), over ``steps`` steps."""
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from fdwev_node.runtime import make_executor
    from fdwev_node.topics import publisher, subscription

    payloads = step_payloads()
    # A namespace of its own (the graph-wide topics remapped into it, as a launch in a namespace
    # does): another graph in the domain, a run's or another null graph's, cannot count as a step.
    namespace = f"/bench_step_floor_{os.getpid()}"
    remaps = [arg for rule in contract.namespace_remaps(namespace) for arg in ("-r", rule)]
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-r", f"__ns:={namespace}", *remaps])
    nodes: dict[str, Node] = {}
    executor = None
    try:
        for name in contract.GRAPH_NODES:
            sim_time = Parameter("use_sim_time", value=name in contract.SIM_TIME_NODES)
            nodes[name] = Node(name, context=context, parameter_overrides=[sim_time])

        publishers: list[tuple[Any, str]] = []

        def forward(node: str, *topics: contract.Topic) -> Callable[[bytes], None]:
            pubs = [(publisher(nodes[node], topic), payloads[topic.name]) for topic in topics]
            publishers.extend((pub, topic.name) for (pub, _), topic in zip(pubs, topics, strict=True))

            def answer(_data: bytes) -> None:
                for pub, data in pubs:
                    pub.publish(data)
            return answer

        keep = [None]

        def held(data: bytes) -> None:
            keep[0] = data

        sim_step = forward(contract.SIM_NODE, *SIM_STEP_TOPICS)
        done: list[float] = []
        count = [0]

        def on_wheel_command(_data: bytes) -> None:
            count[0] += 1
            if count[0] < steps:
                sim_step(b"")
            else:
                done.append(time.perf_counter())

        readers: list[tuple[str, contract.Topic, Callable[[bytes], None]]] = [
            (contract.SIM_NODE, contract.WHEEL_CMD, on_wheel_command),
            (contract.PREVIEW_NODE, contract.ODOM, forward(contract.PREVIEW_NODE, contract.PREVIEW)),
            (contract.TRACKER_NODE, contract.ODOM, held),
            (contract.TRACKER_NODE, contract.PREVIEW,
             forward(contract.TRACKER_NODE, contract.STEERING_CMD, contract.CONTROL_STATUS)),
            (contract.CHASSIS_NODE, contract.ODOM, held),
            (contract.CHASSIS_NODE, contract.WHEEL_STATES, held),
            (contract.CHASSIS_NODE, contract.STEERING_CMD,
             forward(contract.CHASSIS_NODE, contract.WHEEL_CMD)),
        ]
        if with_recorder:
            readers += [(contract.RECORDER_NODE, topic, held) for topic in STEP_TOPICS]
        for node, topic, callback in readers:
            subscription(nodes[node], topic, callback, raw=True)  # the node keeps it
        executor = make_executor(context=context)
        for node in nodes.values():
            executor.add_node(node)
        # Start once every publisher has matched every reader of its topic (a reliable, volatile
        # writer drops what it sent before), as the sim's start gate waits for its readers.
        expected = collections.Counter(topic.name for _, topic, _ in readers)
        expected[contract.CLOCK.name] += len(contract.SIM_TIME_NODES)  # their time sources
        deadline = time.monotonic() + match_timeout_s
        while any(pub.get_subscription_count() < expected[name] for pub, name in publishers):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the null graph's readers were not matched within {match_timeout_s:g} s")
            executor.spin_once(timeout_sec=0.02)
        for _ in range(10):  # discovery's last answers, before the clock starts
            executor.spin_once(timeout_sec=0.01)
        start = time.perf_counter()
        sim_step(b"")
        while not done:
            before, waited = count[0], time.monotonic()
            while not done and count[0] == before:
                if time.monotonic() - waited > STALL_S:
                    raise RuntimeError(f"the null graph stalled after {count[0]} of {steps} steps")
                executor.spin_once(timeout_sec=STALL_S)
        return (done[0] - start) / steps
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes.values():
            node.destroy_node()
        rclpy.shutdown(context=context)


@dataclass
class GraphStep:
    """One composed run's step: its wall time [s] and its callbacks' totals."""

    step_s: float
    real_time_factor: float
    callbacks: dict[str, CallbackTime]
    steps: int


def graph_step(controller: str, scenario: str, speed_kmh: float, out: Path) -> GraphStep:
    """One composed run (module docstring, 2.) with its callbacks timed from the first step on."""
    from fdwev_tools.launch import FINAL_STATES, GraphRun

    with timed_callbacks() as totals:
        run = GraphRun(scenario, controller, speed_kmh, out, single_process=True, record=True, quiet=True)
        result = None
        try:
            (sim,) = (node for node in run.composed_nodes if node.get_name() == contract.SIM_NODE)
            while (result := run.poll()) is None and run.watcher.state == "waiting":
                pass
            for total in totals.values():
                total.calls, total.seconds = 0, 0.0
            start, first_step = time.perf_counter(), sim.steps
            while result is None:
                result = run.poll()
            wall, steps = time.perf_counter() - start, sim.steps - first_step
        finally:
            run.stop(finished=result is not None and result.state in FINAL_STATES)
    if result.exit_code != 0:
        raise RuntimeError(f"{controller} run ended {result.state}: {result.message}")
    return GraphStep(wall / steps, float(result.values["real_time_factor"]), dict(totals), steps)


def _spread_us(values: list[float]) -> str:
    return f"{1e6 * statistics.median(values):.0f} ({1e6 * min(values):.0f}-{1e6 * max(values):.0f})"


def main(argv: list[str] | None = None) -> int:
    from fdwev_sim.runner import SimConfig

    parser = OneLineParser(prog="bench_step", description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--floor-steps", type=int, default=2000, help="steps of each null-graph run")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.floor_steps < 1:
        parser.error("--floor-steps must be at least 1")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    period_s = SimConfig().control_period_s
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    floors: dict[bool, list[float]] = {True: [], False: []}
    runs: dict[str, list[GraphStep]] = {c: [] for c in args.controllers}
    with tempfile.TemporaryDirectory(prefix="bench_step_") as tmp:
        for repeat in range(args.repeats):
            for with_recorder in (True, False):
                floors[with_recorder].append(message_floor(args.floor_steps, with_recorder))
            for controller in args.controllers:
                out = Path(tmp) / f"{controller}_{repeat}"
                run = graph_step(controller, args.scenario, args.speed_kmh, out)
                runs[controller].append(run)
                print(f"  repeat {repeat + 1}: floor {1e6 * floors[True][-1]:.0f} us/step "
                      f"({1e6 * floors[False][-1]:.0f} without the recorder); {controller} "
                      f"{1e6 * run.step_s:.0f} us/step ({run.real_time_factor:.1f}x with the timers)",
                      flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"\nThe message floor (null graph, {args.floor_steps} steps, {args.repeats} repeats; "
          "median (min-max)):")
    print(f"  with the recorder's subscriptions: {_spread_us(floors[True])} us per step "
          f"({period_s / statistics.median(floors[True]):.0f}x real time)")
    print(f"  without them: {_spread_us(floors[False])} us per step")
    floor = statistics.median(floors[True])
    for controller, repeats in runs.items():
        step = statistics.median(r.step_s for r in repeats)
        print(f"\n{controller}, {args.scenario} at {args.speed_kmh:g} km/h composed: "
              f"{_spread_us([r.step_s for r in repeats])} us per step; per callback, median over the "
              "repeats:")
        print("| node:topic | calls per step | us per call | us per step | share of the step |")
        print("|---|---|---|---|---|")
        names = {name for r in repeats for name, total in r.callbacks.items() if total.calls}
        per_step = {name: statistics.median(r.callbacks.get(name, CallbackTime()).seconds / r.steps
                                            for r in repeats)
                    for name in names}
        for name in sorted(names, key=per_step.__getitem__, reverse=True):
            calls = statistics.median(r.callbacks.get(name, CallbackTime()).calls / r.steps for r in repeats)
            if 1e6 * per_step[name] < 0.5:
                continue
            print(f"| {name} | {calls:.2f} | {1e6 * per_step[name] / calls:.1f} | "
                  f"{1e6 * per_step[name]:.1f} | {100 * per_step[name] / step:.0f} % |")
        inside = sum(per_step.values())
        print(f"| (outside the timed callbacks: executor and DDS) | | | {1e6 * (step - inside):.1f} | "
              f"{100 * (step - inside) / step:.0f} % |")
        target = TARGET_RTF[(controller, "composed")]
        budget = period_s / target
        print(f"budget of >= {target:g}x: {1e6 * budget:.0f} us per step; this step {1e6 * step:.0f} us: "
              f"the message floor {1e6 * floor:.0f} us, {1e6 * (step - floor):.0f} us beyond it "
              f"(the timed callbacks together {1e6 * inside:.0f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
