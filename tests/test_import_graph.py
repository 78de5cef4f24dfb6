"""The package's import graph has no cycle, counting every import: at module level, inside functions and under
``if TYPE_CHECKING:`` (docs/architecture.md 2.4: a piece two modules share lives in the lower one)."""

from __future__ import annotations

import ast
import functools
import graphlib
from pathlib import Path

import pytest

import navscope

PACKAGE = Path(navscope.__file__).parent


def _modules() -> dict[str, tuple[Path, bool]]:
    """Every module of the package by dotted name: (file, is a package's ``__init__``)."""
    out: dict[str, tuple[Path, bool]] = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


def _resolve(name: str, modules: dict[str, tuple[Path, bool]]) -> str | None:
    """The deepest module of the package that ``name`` names (``navscope.a.b.func`` -> ``navscope.a.b``)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, dict[str, int]]:
    """module -> {imported module of the package: line of the first such import} (a copy of the one parse)."""
    return {m: dict(e) for m, e in _graph().items()}


@functools.cache
def _graph() -> dict[str, dict[str, int]]:
    modules = _modules()
    graph: dict[str, dict[str, int]] = {}
    for mod, (path, is_pkg) in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        package = mod if is_pkg else mod.rpartition(".")[0]
        edges: dict[str, int] = {}
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    full = ".".join(base + ([node.module] if node.module else []))
                else:
                    full = node.module or ""
                # ``from a import b``: the submodule a.b when there is one, else the module a
                targets = [f"{full}.{a.name}" if f"{full}.{a.name}" in modules else full for a in node.names]
            for t in targets:
                if t.split(".")[0] != "navscope":
                    continue
                r = _resolve(t, modules)
                if r is not None and r != mod:
                    edges.setdefault(r, node.lineno)
        graph[mod] = edges
    return graph


def test_the_graph_sees_imports_inside_functions():
    """The walk is not limited to module-level imports: lazy imports in functions are edges too."""
    g = import_graph()
    # navscope.cli imports every command's library inside the command's function
    assert "navscope.nav" in g["navscope.cli"] and "navscope.sim" in g["navscope.cli"]
    assert len(g) > 60


def test_no_import_cycle():
    g = import_graph()
    try:
        graphlib.TopologicalSorter({m: set(e) for m, e in g.items()}).prepare()
    except graphlib.CycleError as exc:
        cycle = exc.args[1]
        where = ", ".join(f"{a} imports {b} at line {g[a][b]}" for a, b in zip(cycle[:-1], cycle[1:]))
        pytest.fail(f"import cycle {' -> '.join(cycle)} ({where})")


def test_only_the_command_line_imports_rich():
    """Presentation in one place: the library reports progress and returns data; cli.py and present.py draw."""
    allowed = {"navscope.cli", "navscope.cli.present"}
    found = []
    for mod, (path, _) in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            if any(n.split(".")[0] == "rich" for n in names) and mod not in allowed:
                found.append(f"{mod}:{node.lineno}")
    assert not found, f"rich imported outside the command line: {', '.join(found)}"


# The house (docs/architecture.md 2.4): each room (a subpackage, or a module at the package root) on a floor;
# an import may only go down to a lower floor. The package's own __init__ (the public API, which names
# everything lazily) stands above them all, and the Rust core (navscope._core) below them all.
FLOORS: tuple[tuple[str, ...], ...] = (
    ("navscope.errors",),
    ("navscope.base",),
    ("navscope.trajectory",),
    ("navscope.dataset",),
    ("navscope.icp",),
    ("navscope.io",),
    ("navscope.rundir",),
    ("navscope.sim",),
    ("navscope.nav",),
    ("navscope.analysis",),
    ("navscope.reference",),
    ("navscope.evaluate",),
    ("navscope.singularity",),
    ("navscope.viz",),
    ("navscope.report", "navscope.foxglove", "navscope.calibrate"),
    ("navscope.run",),
    ("navscope.campaign",),
    ("navscope.cli",),
)


def _room(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def test_every_import_goes_down_a_floor():
    floor = {room: k for k, rooms in enumerate(FLOORS) for room in rooms}
    g = import_graph()
    rooms = {_room(m) for m in g if m != "navscope"}
    unplaced = sorted(rooms - set(floor))
    assert not unplaced, f"rooms on no floor (add them to FLOORS and docs/architecture.md 2.4): {unplaced}"
    up = []
    for mod, edges in g.items():
        if mod == "navscope":
            continue
        for target, line in edges.items():
            a, b = _room(mod), _room(target)
            if target == "navscope" or a == b:
                continue  # `from navscope import _core`: the Rust core, below every floor
            if floor[b] >= floor[a]:
                up.append(f"{mod}:{line} imports {target} ({a} on floor {floor[a]}, {b} on floor {floor[b]})")
    assert not up, "imports that do not go down a floor:\n" + "\n".join(up)
