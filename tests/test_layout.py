"""The package's layers follow the data flow: mechanisms -> paving -> regions -> tasks.

A module may import from its own layer or a lower one, never a higher one, and the
engine never imports web code; the module graph has no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parent.parent / "region_engine"
LAYER = {
    "errors": 0,
    "compiled": 0,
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


def _imports(path: Path) -> tuple[set[str], set[str]]:
    """(engine modules imported, top-level external packages imported)."""
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    inner, outer = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join([*base, *(node.module.split(".") if node.module else [])])
                names = [f"{target}.{a.name}" for a in node.names] if not node.module else [target]
                inner.update(names)
            elif node.module:
                (inner if node.module.startswith("region_engine") else outer).add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            outer.update(a.name.split(".")[0] for a in node.names)
    return inner, outer


def _layer(mod: str) -> int:
    parts = mod.split(".")
    return LAYER.get(parts[1] if len(parts) > 1 else "", LAYER[""])


def test_layers_point_down_and_no_cycle() -> None:
    files = sorted(ROOT.rglob("*.py"))
    modules = {_module(p) for p in files}
    graph = nx.DiGraph()
    for p in files:
        mod = _module(p)
        inner, outer = _imports(p)
        assert not outer & WEB, f"{mod} imports web code: {outer & WEB}"
        for target in inner:
            while target not in modules and "." in target:
                target = target.rsplit(".", 1)[0]
            if target == mod or (target == "region_engine" and mod == "region_engine"):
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
        inner, _ = _imports(p)
        named = {t for t in inner if t.startswith("region_engine.mechanisms")}
        seen += len(named)
        assert all(t.startswith("region_engine.mechanisms.mechanism") for t in named), (mod, named)
    assert seen > 10
