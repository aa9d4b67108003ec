"""A run's state and outcome, and the fault counters that make a reached goal degraded.

The sim reports its :class:`RunState` on /diagnostics; the launcher, the metrics and the bag
reader fold the graph's fault counters from the statuses (:func:`fault_counts`) and judge the
run (:func:`run_outcome`). Plain data: no numpy, no ROS, so the launcher reads the statuses
without loading the sim's plant.
"""

from __future__ import annotations

from enum import Enum

from fdwev_common import graph_contract as contract


class RunState(str, Enum):
    """The sim's state of a run (its run status on /diagnostics), and the degraded outcome."""

    WAITING = "waiting"
    RUNNING = "running"
    GOAL_REACHED = "goal_reached"
    COLLISION = "collision"
    TIMEOUT = "timeout"
    #: The run's outcome (:func:`run_outcome`), never the sim's own state: the goal was reached,
    #: but some node reported a fault on the way (a fallback, a rejected or stale input).
    GOAL_REACHED_DEGRADED = "goal_reached_degraded"

    @property
    def finished(self) -> bool:
        return self not in (RunState.WAITING, RunState.RUNNING)


#: The counters, by status name on /diagnostics, whose any non-zero value makes a reached goal
#: :attr:`RunState.GOAL_REACHED_DEGRADED`. The sim's own: steps advanced on a held command and
#: rejected wheel commands; the chassis': fallback episodes, rejected steering commands, steps the
#: watchdog answered, undecodable odometry, steps the tracker refused; the tracker's: rejected
#: trajectories, undecodable odometry or preview bytes.
FAULT_COUNTERS: dict[str, tuple[str, ...]] = {
    contract.SIM_RUN_STATUS: ("command_timeouts", "rejected_commands"),
    contract.CHASSIS_STATUS: (
        "fallback_episodes", "rejected_commands", "stale_steps", "rejected_odometry", "rejected_wheel_states",
        "tracker_refusals",
    ),
    contract.TRACKER_STATUS: ("rejected_trajectories", "rejected_inputs"),
}
#: The short names of the statuses in :func:`fault_counts`' keys.
_FAULT_SOURCES = {contract.SIM_RUN_STATUS: "sim", contract.CHASSIS_STATUS: "chassis",
                  contract.TRACKER_STATUS: "tracker"}


def fault_counts(status_name: str, values: dict[str, str], counts: dict[str, int]) -> None:
    """Fold one status' key-values into ``counts`` (``source.counter``: the highest value seen;
    the counters only grow, and a status without the key leaves it as it was)."""
    source = _FAULT_SOURCES.get(status_name)
    if source is None:
        return
    for key in FAULT_COUNTERS[status_name]:
        if key in values:
            name = f"{source}.{key}"
            counts[name] = max(counts.get(name, 0), int(float(values[key])))


def run_outcome(sim_state: str, counts: dict[str, int]) -> str:
    """The run's outcome: the sim's final state, except that a reached goal with any fault
    counted (:data:`FAULT_COUNTERS`) is :attr:`RunState.GOAL_REACHED_DEGRADED`."""
    if sim_state == RunState.GOAL_REACHED.value and any(counts.values()):
        return RunState.GOAL_REACHED_DEGRADED.value
    return sim_state
