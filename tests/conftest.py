"""Test-session set-up: an isolated ROS domain, fixtures for ROS graphs and node processes, and
the ``ros`` marker.

A test needs ROS when it builds an rclpy graph, starts node processes or runs the launcher. It
is marked ``ros`` automatically when it uses the ``ros_graph`` or ``node_process`` fixture, or
when its module imports rclpy, directly or through the project's or the tests' own modules
(read from the source, not imported); a test that needs ROS otherwise (a node or launcher in a
subprocess) carries ``@pytest.mark.ros`` or a module-level ``pytestmark``. A selection without
``ros`` tests (``-m "not ros"``) does not even collect the modules that import rclpy, and an
import of rclpy by a test of that selection fails, naming the marker: the fast loop over the
cores stays free of ROS.
"""

from __future__ import annotations

import ast
import functools
import importlib.abc
import itertools
import os
import re
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
from _pytest.mark.expression import Expression

from fdwev_tools.dds_discovery import use_start_up_profile
from fdwev_tools.domain_claim import DomainClaim, claim_domain_id

if TYPE_CHECKING:
    from ros_harness import NodeProcess, RosGraph

#: The session's domain claim, held for the life of the process (fdwev_tools.domain_claim).
_DOMAIN_CLAIMS: list[DomainClaim] = []


def _claim_domain_id() -> str:
    claim = claim_domain_id()
    _DOMAIN_CLAIMS.append(claim)
    return str(claim.domain_id)


# Before anything imports rclpy: one domain per test session, discovery on this host only.
# FDWEV_TEST_DOMAIN_ID lets CI choose explicitly.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("FDWEV_TEST_DOMAIN_ID") or _claim_domain_id()
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# The session's participants (a launcher's among them) and node processes use the launcher's
# start-up profile, as a launch does: Fast DDS reads it at a process's first participant.
use_start_up_profile()
os.environ.setdefault("MPLBACKEND", "Agg")


#: Fixtures that make a test a ROS test.
ROS_FIXTURES = frozenset({"ros_graph", "node_process"})
#: Top-level packages whose import makes a module a ROS module.
ROS_PACKAGES = frozenset({"rclpy"})
TESTS_DIR = Path(__file__).resolve().parent
SOURCE_DIRS = (TESTS_DIR, TESTS_DIR.parent / "src")
_MARK_EXPRESSION_WORDS = frozenset({"and", "or", "not", "ros"})


def _module_file(name: str) -> Path | None:
    """The file of a module of the project or of the tests, or None (a third-party module)."""
    parts = name.split(".")
    for root in SOURCE_DIRS:
        for candidate in (root.joinpath(*parts).with_suffix(".py"), root.joinpath(*parts, "__init__.py")):
            if candidate.is_file():
                return candidate
    return None


def _imported_names(file: Path, *, top_level_only: bool) -> set[str]:
    """Modules ``file`` imports (with their parent packages and, for ``from a import b``, a.b)."""
    tree = ast.parse(file.read_text(encoding="utf-8"), str(file))
    # Top level: module-level statements (also inside try/if), not the bodies of functions or
    # classes; never ``if TYPE_CHECKING:`` (not run).
    statements = [
        s for s in tree.body
        if not (isinstance(s, ast.If) and isinstance(s.test, ast.Name) and s.test.id == "TYPE_CHECKING")
        and (not top_level_only or not isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)))
    ]
    nodes = [node for statement in statements for node in ast.walk(statement)]
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            modules = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        for module in modules:
            parts = module.split(".")
            names.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
    return names


@functools.cache
def _imports_ros(file: Path, top_level_only: bool = True) -> bool:
    """Whether importing ``file`` (or, for a test module, running it) imports a ROS package."""
    for name in _imported_names(file, top_level_only=top_level_only):
        if name.split(".")[0] in ROS_PACKAGES:
            return True
        inner = _module_file(name)
        if inner is not None and inner != file and _imports_ros(inner):
            return True
    return False


def _selection_excludes_ros(mark_expression: str) -> bool:
    """Whether ``-m`` deselects every test marked ``ros``, whatever its other marks."""
    if not mark_expression:
        return False
    expression = Expression.compile(mark_expression)
    others = sorted(set(re.findall(r"[A-Za-z_][\w.]*", mark_expression)) - _MARK_EXPRESSION_WORDS)
    if len(others) > 8:  # too many combinations to try: keep every module
        return False
    return not any(
        expression.evaluate(lambda name, on=on, **_kwargs: name == "ros" or name in on)
        for k in range(len(others) + 1)
        for on in itertools.combinations(others, k)
    )


class _RosImportRefused(importlib.abc.MetaPathFinder):
    """Under a selection without ``ros`` tests: an import of rclpy is a test that lacks the mark."""

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: Any = None) -> None:
        if fullname.split(".")[0] in ROS_PACKAGES:
            raise ImportError(
                f"{fullname} imported by a test of a selection without 'ros' tests: mark the test "
                "@pytest.mark.ros (tests/conftest.py)"
            )


_EXCLUDES_ROS = pytest.StashKey[bool]()


def pytest_configure(config: pytest.Config) -> None:
    if _selection_excludes_ros(config.option.markexpr):
        sys.meta_path.insert(0, _RosImportRefused())
        config.stash[_EXCLUDES_ROS] = True


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """Modules that import rclpy are not collected by a selection without ``ros`` tests."""
    if config.stash.get(_EXCLUDES_ROS, False) and collection_path.suffix == ".py" \
            and collection_path.name.startswith("test_") and _imports_ros(collection_path, False):
        return True
    return None


@pytest.hookimpl(tryfirst=True)  # before the mark plugin selects by -m
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        module = getattr(item, "path", None)
        if ROS_FIXTURES & set(getattr(item, "fixturenames", ())) or (
            module is not None and module.suffix == ".py" and _imports_ros(Path(module), False)
        ):
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros_graph() -> Iterator[RosGraph]:
    """An rclpy context + executor for nodes created inside the test process."""
    from ros_harness import RosGraph

    graph = RosGraph()
    try:
        yield graph
    finally:
        graph.close()


@pytest.fixture
def node_process(tmp_path: Path) -> Iterator:
    """Start node subprocesses: ``node_process("fdwev_sim.sim_node", ["-p", "mode:=lockstep"])``.

    Every process started is stopped and reaped after the test, pass or fail; its output is
    printed when the test fails.
    """
    started: list[NodeProcess] = []

    from ros_harness import NodeProcess

    def start(module: str, ros_args: list[str] | None = None, name: str | None = None) -> NodeProcess:
        proc = NodeProcess(module, ros_args or [], tmp_path, name)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()
        print(f"----- output of {proc.name} -----\n{proc.output()[-4000:]}")
