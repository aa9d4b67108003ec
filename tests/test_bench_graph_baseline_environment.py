"""scripts/bench_graph runs another checkout with that checkout's own interface libraries: this
venv's library path and the ROS wheels' bootstrap mark are not passed on (with them, another
checkout's Python loaded this tree's C type support, and a message whose fields differ between
the two trees could not convert)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from fdwev_tools.bench import graph


def test_another_tree_gets_no_library_path_of_this_venv_nor_the_bootstrap_mark(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    ours = str(graph.THIS_TREE / ".venv" / "lib")
    monkeypatch.setenv("LD_LIBRARY_PATH", os.pathsep.join([ours, "/opt/vendor/lib"]))
    monkeypatch.setenv("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "1")
    env = graph.tree_environment(tmp_path)
    assert env["LD_LIBRARY_PATH"] == "/opt/vendor/lib"
    assert "_ROS_WHEELS_BOOTSTRAP_COMPLETE" not in env
    same = graph.tree_environment(graph.THIS_TREE)
    assert same["LD_LIBRARY_PATH"].split(os.pathsep)[0] == ours
    assert same["_ROS_WHEELS_BOOTSTRAP_COMPLETE"] == "1"
