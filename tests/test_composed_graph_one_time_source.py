"""A composed graph has one time source: /clock is read by the launcher's node (its time source,
which every node on sim time follows) and the recorder (which records it), not once per node;
every node's clock still runs on the sim's time."""

from __future__ import annotations

from pathlib import Path

import pytest

from fdwev_common import graph_contract as contract
from fdwev_tools.launch import GraphRun

pytestmark = pytest.mark.ros  # the launcher's graph


def test_composed_nodes_follow_the_sim_time_of_one_clock_subscription(tmp_path: Path) -> None:
    run = GraphRun("park", "cc", 30.0, tmp_path, single_process=True, quiet=True)
    try:
        while float(run.watcher.values.get("sim_time_s", 0.0)) < 1.0:
            result = run.poll()
            assert result is None, result
        readers = run.node.get_subscriptions_info_by_topic(contract.CLOCK.name)
        assert sorted(r.node_name for r in readers) == [contract.SUPERVISOR_NODE, contract.RECORDER_NODE]
        sim_time_ns = {node.get_name(): node.get_clock().now().nanoseconds for node in run._nodes}
        on_sim_time = {name: ns for name, ns in sim_time_ns.items() if name != contract.SIM_NODE}
        assert set(on_sim_time) == set(contract.SIM_TIME_NODES)
        # The wall clock would be decades of nanoseconds; the sim's is about a second.
        assert all(0 < ns < 60 * 10**9 for ns in on_sim_time.values()), on_sim_time
        assert len(set(on_sim_time.values())) == 1, on_sim_time  # all on the one source's time
    finally:
        run.stop()
