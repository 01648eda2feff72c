"""The package's layers follow the data flow: mechanisms -> paving -> regions -> tasks.

A module may import from its own layer or a lower one, never a higher one, and the
engine never imports web code; the module graph has no cycle. The service (app/) has no
import cycle either, its settings are a leaf, and it reads the engine through the engine's
public names only (`from region_engine import ...`, and the studies package).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parent.parent / "region_engine"
APP = ROOT.parent / "app"
PUBLIC_ENGINE = {"region_engine", "region_engine.studies"}
LAYER = {
    "errors": 0,
    "compiled": 0,
    "collector": 0,
    "mechanisms": 1,
    "paving": 2,
    "regions": 3,
    "tasks": 4,
    "persistence": 5,
    "studies": 5,
    "": 6,
}
WEB = {"fastapi", "starlette", "uvicorn", "app", "httpx"}


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every module `path` imports, by its dotted name (relative imports resolved; for
    `from package import name`, `package.name`, which may be a module or not)."""
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, *(node.module.split(".") if node.module else [])])
                found.update([f"{target}.{a.name}" for a in node.names] if not node.module else [target])
            elif node.module:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return found


def _within(target: str, modules: set[str]) -> str:
    """The module of `modules` that `target` (a module or a name in one) is."""
    while target not in modules and "." in target:
        target = target.rsplit(".", 1)[0]
    return target


def _layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYER.get(parts[1] if len(parts) > 1 else "", LAYER[""])


def test_layers_point_down_and_no_cycle() -> None:
    files = sorted(ROOT.rglob("*.py"))
    modules = {_module(p) for p in files}
    graph = nx.DiGraph()
    for p in files:
        mod = _module(p)
        imported = _imports(p)
        outer = {m.split(".")[0] for m in imported if not m.startswith("region_engine")}
        assert not outer & WEB, f"{mod} imports web code: {outer & WEB}"
        for target in (_within(m, modules) for m in imported if m.startswith("region_engine")):
            if target == mod or target == "region_engine":
                continue
            graph.add_edge(mod, target)
            if mod.count(".") and target.count("."):
                assert _layer(target) <= _layer(mod), f"{mod} (layer {_layer(mod)}) imports {target} (higher)"
    assert graph.number_of_edges() > 30  # the walk saw the real imports
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import cycles: {cycles}"


def test_the_cells_regions_and_tasks_name_no_mechanism() -> None:
    """Below mechanisms/ (the tree, labels, proofs, regions, tasks), engine modules reach mechanisms
    only through the interface (mechanisms.mechanism): the connectedness proof, transitions and
    joins read what a mechanism supplies, never a mechanism's own module."""
    seen = 0
    for p in sorted(ROOT.rglob("*.py")):
        mod = _module(p)
        if _layer(mod) <= LAYER["mechanisms"] or _layer(mod) > LAYER["tasks"]:
            continue
        named = {t for t in _imports(p) if t.startswith("region_engine.mechanisms")}
        seen += len(named)
        assert all(t.startswith("region_engine.mechanisms.mechanism") for t in named), (mod, named)
    assert seen > 10


def test_the_service_has_no_cycle_and_reads_the_engine_by_its_public_names() -> None:
    files = sorted(APP.rglob("*.py"))
    modules = {_module(p) for p in files}
    graph = nx.DiGraph()
    for p in files:
        mod = _module(p)
        imported = _imports(p)
        engine = {m for m in imported if m.split(".")[0] == "region_engine"}
        assert engine <= PUBLIC_ENGINE, f"{mod} imports engine internals: {sorted(engine - PUBLIC_ENGINE)}"
        for target in (_within(m, modules) for m in imported if m.split(".")[0] == "app"):
            if target != mod and target != "app":
                graph.add_edge(mod, target)
    assert graph.number_of_edges() > 30  # the walk saw the real imports
    assert not list(graph.successors("app.settings")), "app.settings must import nothing of the app"
    for router in ("app.routes.service", "app.routes.feasibility", "app.routes.regions", "app.routes.manipulators"):
        assert router in graph, f"{router}: one router per resource"
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import cycles: {cycles}"
