"""The packages are layered: no import cycle between them, and no algorithm core imports ROS.

Read from the sources (no module is imported), so the check holds for every module, also those
no test imports."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ROS_TOP_LEVEL = {"rclpy", "rcl_interfaces", "rosgraph_msgs", "std_msgs", "nav_msgs", "geometry_msgs",
                 "sensor_msgs", "diagnostic_msgs", "visualization_msgs", "tf2_msgs", "fdwev_msgs"}
#: Modules that are ROS adapters by design (nodes and the tools that talk to a live graph).
ROS_ADAPTER_PACKAGES = {"fdwev_node", "fdwev_tools"}


def _modules() -> dict[str, Path]:
    found = {}
    for path in SRC.glob("fdwev_*/**/*.py"):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _imported(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports, outside ``if TYPE_CHECKING:`` blocks."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(child) for child in ast.walk(node))
    names = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _is_node_module(name: str) -> bool:
    return name.endswith("_node") or name.rsplit(".", 1)[-1].endswith("_node")


def test_the_package_import_graph_has_no_cycle() -> None:
    edges: dict[str, set[str]] = {}
    for name, path in _modules().items():
        package = name.split(".")[0]
        for imported in _imported(path):
            target = imported.split(".")[0]
            if target.startswith("fdwev_") and target != package and target != "fdwev_msgs":
                edges.setdefault(package, set()).add(target)
    done: set[str] = set()

    def visit(package: str, trail: tuple[str, ...]) -> None:
        assert package not in trail, "import cycle: " + " -> ".join((*trail, package))
        if package in done:
            return
        for target in sorted(edges.get(package, ())):
            visit(target, (*trail, package))
        done.add(package)

    for package in sorted(edges):
        visit(package, ())


def test_no_algorithm_core_imports_ros() -> None:
    offenders = []
    for name, path in _modules().items():
        package = name.split(".")[0]
        if package in ROS_ADAPTER_PACKAGES or _is_node_module(name) or package == "fdwev_msgs_py":
            continue
        ros = {imported for imported in _imported(path) if imported.split(".")[0] in ROS_TOP_LEVEL}
        if ros:
            offenders.append(f"{name} imports {sorted(ros)}")
    assert not offenders, offenders


def _top_level_names(path: Path) -> set[str]:
    """The names a module defines at its top level (also inside top-level ``if``/``try``)."""
    names: set[str] = set()
    pending = list(ast.parse(path.read_text(encoding="utf-8")).body)
    while pending:
        node = pending.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            pending += [*node.body, *getattr(node, "orelse", []), *getattr(node, "finalbody", [])]
            pending += [child for handler in getattr(node, "handlers", []) for child in handler.body]
    return names


def test_every_name_imported_from_the_project_exists_there() -> None:
    """A name imported from one of the project's modules is defined there (or is a submodule):
    read from the sources, so a module no test imports cannot lose a name another one uses."""
    modules = _modules()
    defined = {name: _top_level_names(path) for name, path in modules.items()}
    missing = []
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in modules:
                missing += [f"{name} imports {alias.name} from {node.module}" for alias in node.names
                            if alias.name not in defined[node.module]
                            and f"{node.module}.{alias.name}" not in modules]
    assert not missing, missing
