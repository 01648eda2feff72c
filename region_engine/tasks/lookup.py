"""Point location for a few points: one table read per configuration, no tree descent.

`locate` is vectorised for many points; for a handful (a typical point-to-point request)
its numpy calls cost more than the work. Here locate's raster and dense blocks (`_Sheets`:
under each raster cell finer than the raster, the leaf of each deepest cell) are read by one
compiled kernel (numba) over the whole batch: a point's leaf in every working mode is one or
two reads. When the blocks stop above the deepest cells (too many), small requests use `locate`.
The inverse kinematics (the mechanism's compiled form where it has one, bit for bit its
`all_modes`) and the local exact check are locate's, so the answer is locate's, array for array
(tests/test_fast_paths.py).
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass, field

import numpy as np

from ..mechanisms.mechanism import mode_name
from ..regions.model import RegionModel
from .locate import Location, _resolve, _sheets, inverse_kinematics, locate


@dataclass(frozen=True)
class Table:
    """Per model, read by every small request (built once, shared read-only)."""

    cells: np.ndarray  # (W, R, ..., R) per raster cell: global leaf id, or -2 - block where leaves are finer
    blocks: np.ndarray  # (blocks, B, ..., B) global leaf id of each deepest cell (locate's, at lev1 = depth)
    shift: int  # depth - raster level: deepest cell index >> shift = raster cell
    certified: np.ndarray  # (leaves + 1, 3) [leaf, det sign + 1] -> aspect if the leaf proves it (inside or
    # connected), else -1
    region_of: np.ndarray  # aspect -> N-region index (int64)
    distance: np.ndarray  # aspect-graph distance (number of branch changes), C-contiguous float
    flat: tuple[np.ndarray, np.ndarray, np.ndarray]  # the three arrays above, flat (views)
    box: np.ndarray  # (3, dim): the trees' low corner, high corner and width
    modes: tuple[str, ...]  # the working modes' names, e.g. "+-+"
    regions: tuple[str, ...]  # the N-regions' ids
    named: dict[int, tuple[str, ...]] = field(default_factory=dict)  # N-regions as bits -> their ids, sorted

    def region_names(self, bits: int) -> list[str]:
        """The sorted ids of the N-regions whose bits are set (few_kernels.few_task's mask)."""
        found = self.named.get(bits)
        if found is None:  # a new combination: kept (a dict write is atomic; a race computes it twice)
            found = self.named[bits] = tuple(sorted(n for g, n in enumerate(self.regions) if bits >> g & 1))
        return list(found)


_TABLES: weakref.WeakKeyDictionary[RegionModel, Table | None] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def _build(model: RegionModel) -> Table | None:
    sheets, tree0 = _sheets(model), model.trees[0]
    dim, depth = tree0.dim, tree0.depth
    if sheets.lev1 < depth:  # locate's blocks stop above the deepest cells (too many to keep)
        return None
    shift = depth - (sheets.raster.shape[1].bit_length() - 1)
    kind = sheets.blocks.dtype
    cells = sheets.raster
    blocks = sheets.blocks.reshape(len(sheets.blocks), *(2**shift,) * dim)
    # what locate certifies (`_Sheets.target`): the aspect a leaf proves for a configuration's det A sign
    certified = np.full((len(sheets.aspect) + 1, 3), -1, dtype=kind)  # the last row: no leaf (index -1)
    leaves = np.arange(len(sheets.aspect))
    for sign in (-1, 1):
        certified[:-1, sign + 1] = sheets.target(leaves, np.full(len(leaves), sign))
    return Table(
        cells=cells,
        blocks=blocks,
        shift=shift,
        certified=certified,
        region_of=np.ascontiguousarray(model.region_of, dtype=np.int64),
        distance=np.ascontiguousarray(model.distance, dtype=float),
        flat=(cells.reshape(-1), blocks.reshape(-1), certified.reshape(-1)),
        box=np.stack([tree0.box_lo, tree0.box_hi, tree0.box_hi - tree0.box_lo]).astype(float),
        modes=tuple(mode_name(m) for m in model.modes),
        regions=tuple(r.id for r in model.regions),
    )


def table(model: RegionModel) -> Table | None:
    """The model's lookup table (None when locate's blocks stop above the deepest cells:
    `locate.MAX_BLOCK_CELLS`)."""
    tab = _TABLES.get(model, False)  # built: no lock (a dict read is atomic)
    if tab is not False:
        return tab
    with _LOCK:
        if model not in _TABLES:
            _TABLES[model] = _build(model)
        return _TABLES[model]


@dataclass(slots=True)
class FewLocation:
    """`Location`'s fields as Python lists [point][mode] (joints [point][mode][leg])."""

    valid: list[list[bool]]
    joints: list[list[list[float]]]
    det_sign: list[list[int]]
    aspect: list[list[int]]
    certified: list[list[bool]]
    legs: int
    aspect_array: np.ndarray  # `aspect` as an int64 array
    unresolved: list[int]  # the points with a valid configuration of no aspect (locate's local check failed)

    def location(self) -> Location:
        k, w = len(self.valid), len(self.valid[0]) if self.valid else 0
        return Location(
            valid=np.array(self.valid, dtype=bool).reshape(k, w),
            joints=np.array(self.joints, dtype=float).reshape(k, w, self.legs),
            det_sign=np.array(self.det_sign, dtype=np.int8).reshape(k, w),
            aspect=np.array(self.aspect, dtype=np.int64).reshape(k, w),
            certified=np.array(self.certified, dtype=bool).reshape(k, w),
        )


def locate_lists(model: RegionModel, points: np.ndarray, tab: Table) -> FewLocation:
    """`locate(model, points)` for a few points, as lists: the same values, step for step."""
    mech, tree0 = model.mechanism, model.trees[0]
    p = np.asarray(points, dtype=float).reshape(-1, mech.dim)
    q = p
    if any(tree0.periodic):  # as locate (periodic axes modulo), then as tree.cell_index (once more)
        p = tree0.wrap(p)
        q = tree0.wrap(p)
    valid, joints, det = inverse_kinematics(model, p, compiled=True)
    from .few_kernels import read_table  # numba, loaded on first use

    ok, sign, aspect, todo = read_table(q, valid, det, joints, mech.det_tolerance, tab.box, 2**tree0.depth, *tab.flat,
                             tab.cells.shape[1], tab.shift)  # fmt: skip
    certified = (aspect >= 0).tolist()
    unresolved = []
    if todo:  # near a boundary: locate's local exact check, every sheet in one call as locate makes it
        rows, cols = np.nonzero(ok & (aspect < 0))
        aspect[rows, cols] = _resolve(model, _sheets(model), rows, cols, p, sign[rows, cols])
        unresolved = np.flatnonzero((ok & (aspect < 0)).any(axis=1)).tolist()
    return FewLocation(ok.tolist(), joints.tolist(), sign.tolist(), aspect.tolist(), certified, mech.n_legs, aspect,
                       unresolved)  # fmt: skip


def locate_few(model: RegionModel, points: np.ndarray, tab: Table | None = None) -> Location:
    """`locate(model, points)`, faster for a few points (the same arrays); `tab`: table(model)."""
    tab = tab or table(model)
    if tab is None:
        return locate(model, points)
    return locate_lists(model, points, tab).location()
