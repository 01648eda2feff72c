"""Building a region model: mechanism -> one tree per working mode -> aspects ->
transitions -> aspect graph -> R_j and N-regions -> the immutable `RegionModel`."""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from typing import Any

import networkx as nx
import numpy as np

from ..mechanisms.mechanism import ALL, Mechanism, WorkingMode
from ..paving.labels import BOUNDARY, connected_label, label_cells
from ..paving.retraction import connected_parts, corner_codes, has_certificate
from ..paving.tree import CellTree, build_trees, split_leaves
from .aspects import Aspect, order_key, sheet_components
from .corridors import Proofs
from .crossings import crossing_transitions
from .graph import aspect_graph
from .kept_necks import keep_necks
from .model import NRegion, RegionModel, connected_aspect_array
from .pictures import model_geometry
from .refine import refined_transitions
from .transitions import find_transitions
from .volumes import compute_volumes

__all__ = [
    "DEFAULT_DEPTH",
    "PHASES",
    "BuildProgress",
    "assemble",
    "build_model",
    "build_sheets",
    "default_depth",
    "finish_model",
]

ORPHAN_ROUNDS = 3  # rounds of splitting connected leaves whose parts reach no inside leaf
DEFAULT_DEPTH = 11  # smallest cell = 1/2048 of the workspace box's sides
# a design's depth when none is asked for, by workspace dimension: a 3-D tree at depth 11 would
# have 8^11 cells; depth 8 (1/256 of the box per axis) is the first at which every held-out 3-DOF
# design (issue 23) gives the reference grid's aspect and N-region counts and volumes within 2%
# (at depth 7 the limited 3-RRR has one aspect too many and a volume 3.7% off)
DEFAULT_DEPTHS = {2: DEFAULT_DEPTH, 3: 8}
REFINE_DIMS = {2: True, 3: True}  # joins below the deepest cells (2-D: refine.py, 3-D: crossings.py)

# The phases of a build-and-save, in order, and the share of its time each takes, by workspace
# dimension (measured: the paper's five-bar at depth 11, the Innocenti 3-RPR at depth 7; the
# trees are a fifth of a 3-D build, its volumes two thirds, and the plane's geometry two thirds).
PHASES = ("trees", "aspects", "transitions", "regions", "volumes", "geometry", "save")
SHARES = {
    2: (0.11, 0.04, 0.04, 0.01, 0.11, 0.66, 0.03),
    3: (0.20, 0.05, 0.09, 0.01, 0.63, 0.01, 0.01),
}


def default_depth(mech: Mechanism) -> int:
    """The tree depth used for `mech` when none is given."""
    return DEFAULT_DEPTHS.get(mech.dim, 6)


class BuildProgress:
    """Calls `callback(fraction done, cells evaluated, phase)` as the phases go (`report(phase,
    fraction within it)`); the fraction is of the work of `phases` (default: the whole
    build-and-save). A two-argument callback (fraction, cells) is called without the phase.
    The callback may raise to stop the build."""

    def __init__(self, callback: Callable[..., None] | None, dim: int, phases: tuple[str, ...] = PHASES) -> None:
        self.callback = callback
        by_phase = dict(zip(PHASES, SHARES.get(dim, SHARES[3]), strict=True))
        shares = [by_phase[p] for p in phases]
        total = sum(shares)
        self.share = {p: s / total for p, s in zip(phases, shares, strict=True)}
        self.start = {p: sum(shares[:i]) / total for i, p in enumerate(phases)}
        self.cells = 0
        self.with_phase = callback is not None and _takes_phase(callback)

    def __call__(self, phase: str, fraction: float = 0.0, cells: int | None = None) -> None:
        if self.callback is None:
            return
        if cells is not None:
            self.cells = cells
        done = min(1.0, self.start[phase] + self.share[phase] * min(max(fraction, 0.0), 1.0))
        if self.with_phase:
            self.callback(done, self.cells, phase)
        else:
            self.callback(done, self.cells)


def _takes_phase(callback: Callable[..., None]) -> bool:
    try:
        inspect.signature(callback).bind(0.0, 0, PHASES[0])
    except TypeError:
        return False
    except ValueError:  # no signature to inspect (a builtin): assume the full form
        return True
    return True


def _reporter(progress: Callable[..., None] | BuildProgress | None, dim: int, phases: tuple[str, ...]) -> BuildProgress:
    """A BuildProgress passed on (part of a larger whole), or one over `phases` for a callback."""
    return progress if isinstance(progress, BuildProgress) else BuildProgress(progress, dim, phases)


MODEL_PHASES = PHASES[:4]  # what build_model does; finish_model and a save do the rest


def assemble(
    mech: Mechanism,
    depth: int,
    trees: list[CellTree],
    stats: dict[str, Any] | None = None,
    refine: bool | None = None,
    progress: Callable[..., None] | BuildProgress | None = None,
) -> RegionModel:
    """Aspects, transitions and regions from the sheets' trees (`progress` as for build_model). A
    component of connected leaves' parts with no inside leaf is not an aspect: its leaves are split
    to the deepest level (`split_leaves`) and the sheet's components found again (the model keeps
    those trees)."""
    report = _reporter(progress, mech.dim, MODEL_PHASES[1:])
    report("aspects")
    modes = mech.modes
    found = []  # (key, sheet, sign, leaf ids)
    trees = list(trees)
    proofs = Proofs(mech)  # what the corridor searches work out once (corridors.Proofs)
    necks = []  # per sheet: the inside children of its neck proofs (the last components' own)
    for s, tree in enumerate(trees):
        kids: list[tuple[np.ndarray, np.ndarray]] = []
        comps = sheet_components(mech, modes[s], tree, proofs, kids)
        for _ in range(ORPHAN_ROUNDS):  # parts linked to no inside leaf: their leaves split finer
            orphans = [part_ids for _, ids, part_ids in comps if len(ids) == 0]
            if not orphans:
                break
            tree = trees[s] = split_leaves(tree, np.concatenate(orphans), _classifier(mech, modes[s]))
            kids = []
            comps = sheet_components(mech, modes[s], tree, proofs, kids)
        necks.append(keep_necks(tree, kids))
        for sign, ids, part_ids in comps:
            area = float(tree.volume(ids).sum())
            first = int(min(ids)) if len(ids) else len(tree.label) + int(min(part_ids))  # inside leaves first
            found.append((order_key(sign, s, area, first), s, sign, (ids, part_ids), area))
    found.sort(key=lambda f: f[0])
    aspect_of = [np.full(len(t.label), -1, dtype=np.int64) for t in trees]
    part_of = [connected_aspect_array(t) for t in trees]
    for i, (_, s, sign, (ids, part_ids), _) in enumerate(found):
        aspect_of[s][ids] = i
        part_of[s][part_ids, 0 if sign > 0 else 1] = i
    report("transitions")
    reach: dict = {}  # per sheet, its finest boundary leaves' reach enclosure (crossings read it again)
    transitions = find_transitions(mech, trees, modes, aspect_of, part_of, reach)
    g = aspect_graph(len(found), transitions)
    sign = np.asarray([f[2] for f in found])
    joined = np.empty(len(found), dtype=np.int64)
    for c, comp in enumerate(nx.connected_components(g)):
        joined[list(comp)] = c
    # some same-sign aspects not joined yet: look below the deepest cells (in the plane, clusters of
    # finest cells refined whole; in 3-D, where that costs 2^15 children a cell, refined corridors)
    refine = REFINE_DIMS.get(mech.dim, False) if refine is None else refine
    if refine and any(len(set(joined[sign == s])) > 1 for s in (1, -1)):
        have = {(t.a, t.b) for t in transitions}
        below = refined_transitions if mech.dim == 2 else _crossings(part_of, proofs, reach)
        extra = [t for t in below(mech, trees, modes, aspect_of, sign, joined) if (t.a, t.b) not in have]
        transitions = sorted([*transitions, *extra], key=lambda t: (t.a, t.b))
        g = aspect_graph(len(found), transitions)
    report("regions")
    comps = []
    for comp in nx.connected_components(g):
        members = tuple(sorted(comp))
        sign = found[members[0]][2]
        area = sum(found[i][4] for i in members)
        comps.append(((0 if sign > 0 else 1, -round(area, 9), members[0]), members, sign, area))
    comps.sort(key=lambda c: c[0])
    region_name = {}
    regions = []
    for r, (_, members, sign, area) in enumerate(comps):
        regions.append(NRegion(id=f"N{r + 1}", sign=sign, aspects=members, area_inner=area))
        for i in members:
            region_name[i] = f"N{r + 1}"
    aspects = tuple(
        Aspect(id=f"T{i + 1}", mode=modes[s], sign=sign, sheet=s, area_inner=area, region=region_name[i])
        for i, (_, s, sign, _, area) in enumerate(found)
    )
    for a in (*aspect_of, *part_of):
        a.setflags(write=False)
    return RegionModel(
        mechanism=mech,
        depth=depth,
        modes=modes,
        trees=tuple(trees),
        aspect_of=tuple(aspect_of),
        part_of=tuple(part_of),
        neck_boxes=tuple(necks) if mech.dim >= 3 else (),  # the plane proves none (refine.py's joins)
        aspects=aspects,
        transitions=tuple(transitions),
        regions=tuple(regions),
        stats=stats or {},
        geometry_fn=model_geometry,
        volumes_fn=compute_volumes,
    )


def _crossings(part_of: list[np.ndarray], proofs: Proofs, reach: dict) -> Callable[..., list]:
    """crossings.crossing_transitions in refined_transitions' signature (3-D: refined corridors)."""
    return lambda mech, trees, modes, aspect_of, sign, joined: crossing_transitions(
        mech, trees, modes, aspect_of, part_of, sign, joined, proofs, reach
    )


def _classifier(mech: Mechanism, mode: WorkingMode) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    return lambda a, b: label_cells(mech.enclose(a, b, mode))


def build_sheets(mech: Mechanism, depth: int, progress: Callable[[float, int], None] | None = None) -> list[CellTree]:
    """One tree per working mode; `progress(fraction, cells evaluated)` over all of them."""
    return _build_sheets(mech, depth, progress)[0]


def _rows(mode: Any, rows: np.ndarray) -> Any:
    return mode[rows] if isinstance(mode, np.ndarray) else mode


def _build_sheets(
    mech: Mechanism, depth: int, progress: Callable[[float, int], None] | None = None
) -> tuple[list[CellTree], int]:
    """(trees, distinct boxes enclosed): all working modes' trees built level by level together
    (paving.tree.build_trees), each level's boxes enclosed in one call with a mode per box where
    the mechanism takes one (`enclose_modes`): its legs, the same in every mode, are then worked
    out once per box."""
    lo, hi = mech.workspace_box()
    modes = np.asarray(mech.modes, dtype=np.int64).reshape(len(mech.modes), -1)
    shared = len(mech.modes) > 1 and hasattr(mech, "enclose_modes")

    constrained = getattr(mech, "free_constraints", None) is not None
    level_free: list[np.ndarray] = []  # the free status of the level's boundary boxes, for `settle`

    def classify(a: np.ndarray, b: np.ndarray, sheet: np.ndarray) -> np.ndarray:
        out = np.empty(len(a), dtype=np.int8)
        free = np.empty(len(a), dtype=np.int8)
        if shared:  # the modes of one box next to each other: one chunk of the enclosure holds them
            order = np.lexsort(a.T[::-1])
            enc = mech.enclose_modes(a[order], b[order], modes[sheet[order]])
            out[order] = label_cells(enc)
            if constrained:
                free[order] = enc.free
        else:
            for s in np.unique(sheet):
                rows = np.flatnonzero(sheet == s)
                enc = mech.enclose(a[rows], b[rows], mech.modes[s])
                out[rows] = label_cells(enc)
                if constrained:
                    free[rows] = enc.free
        if constrained:  # build_trees settles this level's boundary boxes next, in this order
            level_free[:] = [free[out == BOUNDARY]]
        return out

    def settle(a: np.ndarray, b: np.ndarray, sheet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """connected_parts of the boxes, only where every configuration is free: the proof covers
        no other box (constraints.free_extra), so those stay boundary without being enclosed again."""
        free = level_free.pop() if level_free else None
        if free is None or len(free) != len(a):
            return _settle(a, b, sheet)
        rows = np.flatnonzero(free == ALL)
        label = np.full(len(a), BOUNDARY, dtype=np.int8)
        code = np.full((len(a), 2), -1, dtype=np.int8)
        if len(rows):
            label[rows], code[rows] = _settle(a[rows], b[rows], sheet[rows])
        return label, code

    def _settle(a: np.ndarray, b: np.ndarray, sheet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mode = modes[sheet] if shared else mech.modes[0] if len(mech.modes) == 1 else None
        if mode is None:  # one call per mode
            status = np.empty((len(a), 2), dtype=np.int8)
            corner = np.empty((len(a), 2, a.shape[1]))
            for s in np.unique(sheet):
                rows = np.flatnonzero(sheet == s)
                status[rows], corner[rows] = connected_parts(mech, a[rows], b[rows], mech.modes[s], corners=True)
        else:
            order = np.lexsort(a.T[::-1])
            status, corner = np.empty((len(a), 2), dtype=np.int8), np.empty((len(a), 2, a.shape[1]))
            status[order], corner[order] = connected_parts(mech, a[order], b[order], _rows(mode, order), corners=True)
        return connected_label(status), corner_codes(a, b, corner)

    periodic = tuple(getattr(mech, "periodic", ()))
    # optional: crossed cells proven connected stay leaves; asked in 3-D, where the cells are what
    # costs (in the plane a depth-11 tree builds in under a second, and the planar geometry,
    # regions/geometry.py, draws cells: it does not cut connected leaves' parts yet)
    proof = has_certificate(mech) and mech.dim >= 3
    return build_trees(classify, lo, hi, depth, len(mech.modes), periodic, progress, settle if proof else None)


def build_model(
    mech: Mechanism, depth: int | None = None, progress: Callable[..., None] | BuildProgress | None = None
) -> RegionModel:
    """Build the whole region model (depth: default_depth(mech) when None); stats record build
    time and cell counts.

    `progress(fraction, cells evaluated, phase)` follows the phases trees, aspects, transitions,
    regions, up to 1.0 at the end; given a BuildProgress (load_or_build's), as fractions of
    its whole (finish_model and a save do the rest)."""
    t0 = time.perf_counter()
    depth = default_depth(mech) if depth is None else depth
    report = _reporter(progress, mech.dim, MODEL_PHASES)
    trees, boxes = _build_sheets(mech, depth, None if report.callback is None else lambda f, c: report("trees", f, c))
    t1 = time.perf_counter()
    stats = {
        "depth": depth,
        "boxes_enclosed": int(boxes),  # distinct boxes the trees enclosed, each once for every mode asking
        "cells_evaluated": int(sum(t.evaluations for t in trees)),
        "leaves": int(sum(len(t.label) for t in trees)),
        "tree_seconds": t1 - t0,
    }
    model = assemble(mech, depth, trees, stats, progress=report)
    split = int(sum(t.evaluations for t in model.trees)) - stats["cells_evaluated"]
    stats["cells_evaluated"] += split  # with leaves split in assemble (each box in its own mode)
    stats["boxes_enclosed"] += split
    stats["leaves"] = int(sum(len(t.label) for t in model.trees))
    stats["build_seconds"] = time.perf_counter() - t0
    report("regions", 1.0)
    return model


def finish_model(model: RegionModel, progress: Callable[..., None] | BuildProgress | None = None) -> RegionModel:
    """Compute the model's lazy parts now (volumes, then geometry), reporting those phases."""
    report = _reporter(progress, model.mechanism.dim, ("volumes", "geometry"))
    report("volumes")
    model.compute_volumes(None if report.callback is None else lambda f: report("volumes", f))
    report("geometry")
    model.compute_geometry(None if report.callback is None else lambda f: report("geometry", f))
    report("geometry", 1.0)
    return model
