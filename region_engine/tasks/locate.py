"""Point location: every configuration of each point, with its aspect and R_j.

A configuration is certified when its point's cell is an inside cell of its sheet.
Near a boundary it is resolved by a local exact check instead: a certified straight
segment (certify.py) from the point to a nearby inside cell of the same sheet and sign
proves that both lie in one aspect. What neither settles is reported unresolved.
"""

from __future__ import annotations

import itertools
import threading
import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import angular_joints
from ..paving.certify import certify_segments
from ..paving.labels import label_sign
from ..regions.model import RegionModel

REACH = 3  # cells around a point searched for an inside cell to link to (in the plane) ...
REACH_3D = 1  # ... and in 3-D, where (2 REACH + 1)^3 neighbours per point cost too much
CANDIDATES = 3  # nearest such cells tried
CERTIFIED, LOCAL_CHECK, UNRESOLVED = "cell", "local-check", "unresolved"


@dataclass(frozen=True)
class Location:
    """Arrays over (point, working mode): the working modes in the model's order."""

    valid: np.ndarray  # configuration exists, joints in limits, det A != 0
    joints: np.ndarray  # (k, modes, legs)
    det_sign: np.ndarray  # (k, modes) +1/-1, 0 where not valid
    aspect: np.ndarray  # (k, modes) aspect index, -1 where none or unresolved
    certified: np.ndarray  # (k, modes) the point's own cell proves the aspect


def _resolve(model: RegionModel, s: int, points: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Aspect of each (uncertified, valid) point by a certified segment to an inside cell."""
    tree = model.trees[s]
    out = np.full(len(points), -1, dtype=np.int64)
    if len(points) == 0:
        return out
    n = 2**tree.depth
    rel = (points - tree.box_lo) / (tree.box_hi - tree.box_lo)
    idx = np.clip(np.floor(rel * n).astype(np.int64), 0, n - 1)
    reach = REACH if tree.dim <= 2 else REACH_3D
    offs = sorted(itertools.product(range(-reach, reach + 1), repeat=tree.dim), key=lambda o: sum(x * x for x in o))
    offs = np.asarray(offs[1:])
    nb = (idx[:, None, :] + offs[None]).reshape(-1, tree.dim)
    row = np.repeat(np.arange(len(points)), len(offs))
    ok = np.all((nb >= 0) & (nb < n), axis=1)
    nb, row = nb[ok], row[ok]
    leaf = tree.containing(tree.depth, nb)
    hit = (leaf >= 0) & (label_sign(tree.label[np.maximum(leaf, 0)]) == sign[row])
    row, leaf = row[hit], leaf[hit]
    # the CANDIDATES nearest distinct inside leaves of each point, tried in one batch
    _, first = np.unique(np.stack([row, leaf], 1), axis=0, return_index=True)
    first = np.sort(first)
    row, leaf = row[first], leaf[first]
    rank = np.arange(len(row)) - np.searchsorted(row, row)
    keep = rank < CANDIDATES
    row, leaf = row[keep], leaf[keep]
    if len(row) == 0:
        return out
    lo, hi = tree.bounds(leaf)
    good = certify_segments(model.mechanism, model.modes[s], sign[row], points[row], 0.5 * (lo + hi))
    for r, lf in zip(row[good][::-1], leaf[good][::-1], strict=True):  # nearest success wins
        out[r] = model.aspect_of[s][lf]
    return out


@dataclass(frozen=True)
class _Sheets:
    """Every sheet's leaves in one numbering (sheet s's leaf i is offset[s] + i), so a few
    vectorised lookups serve all working modes at once (small queries are numpy-call bound)."""

    offset: np.ndarray  # (W,) first global id of each sheet
    aspect: np.ndarray  # (leaves,) aspect index, -1 if none
    sign: np.ndarray  # (leaves,) +1 / -1 for inside(+/-) leaves, else 0
    raster: np.ndarray  # (W, R, ..., R) global leaf id at the coarse raster level, -1 where finer


_SHEETS: weakref.WeakKeyDictionary[RegionModel, _Sheets] = weakref.WeakKeyDictionary()
_SHEETS_LOCK = threading.Lock()


def _sheets(model: RegionModel) -> _Sheets:
    with _SHEETS_LOCK:
        found = _SHEETS.get(model)
        if found is None:
            sizes = [len(t.label) for t in model.trees]
            offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            raster = np.stack(
                [np.where(t._raster[0] >= 0, t._raster[0] + o, -1) for t, o in zip(model.trees, offset, strict=True)]
            )
            found = _SHEETS[model] = _Sheets(
                offset=offset,
                aspect=np.concatenate(model.aspect_of),
                sign=np.concatenate([label_sign(t.label) for t in model.trees]).astype(np.int8),
                raster=raster,
            )
        return found


def locate(model: RegionModel, points: np.ndarray) -> Location:
    mech = model.mechanism
    p = model.trees[0].wrap(np.asarray(points, dtype=float).reshape(-1, mech.dim))  # periodic axes: modulo
    k, w = len(p), len(model.modes)
    sheets = _sheets(model)
    iks, dets = mech.all_modes(p)
    det = np.asarray(dets).T  # (k, W)
    ok = np.stack([ik.valid for ik in iks], axis=1) & (np.abs(det) > mech.det_tolerance)  # NaN compares False
    sign = np.where(ok, np.sign(det), 0).astype(np.int8)
    # every sheet's tree spans the same box and depth: one cell index, one raster lookup for all
    tree0 = model.trees[0]
    inside, idx = index = tree0.cell_index(p)
    shift = tree0.depth - (sheets.raster.shape[1].bit_length() - 1)
    leaf = np.full((w, k), -1, dtype=np.int64)
    leaf[:, inside] = sheets.raster[(slice(None), *(idx >> shift).T)]
    for s in np.flatnonzero((leaf[:, inside] < 0).any(axis=1)):  # leaves finer than the raster
        local = model.trees[s].locate(p, index)
        leaf[s] = np.where(local >= 0, local + sheets.offset[s], -1)
    leaf = leaf.T  # (k, W)
    safe = np.maximum(leaf, 0)
    asp = np.where(leaf >= 0, sheets.aspect[safe], -1)
    certified = ok & (asp >= 0) & (sheets.sign[safe] == sign)
    aspect = np.where(certified, asp, -1)
    todo = ok & ~certified
    for s in np.flatnonzero(todo.any(axis=0)):
        rows = np.flatnonzero(todo[:, s])
        aspect[rows, s] = _resolve(model, s, p[rows], sign[rows, s])
    joints = np.stack([ik.joints for ik in iks], axis=1)  # (k, W, legs)
    joints[~ok] = np.nan
    return Location(valid=ok, joints=joints, det_sign=sign, aspect=aspect, certified=certified)


def region_of(model: RegionModel, loc: Location) -> np.ndarray:
    """(k, modes) N-region index of each configuration, -1 where it has no aspect."""
    return np.where(loc.aspect >= 0, model.region_of[np.maximum(loc.aspect, 0)], -1)


def resolution(loc: Location) -> np.ndarray:
    """How each valid configuration's aspect was settled: cell, local-check, unresolved."""
    out = np.full(loc.valid.shape, "", dtype=object)
    out[loc.valid & loc.certified] = CERTIFIED
    out[loc.valid & ~loc.certified & (loc.aspect >= 0)] = LOCAL_CHECK
    out[loc.valid & (loc.aspect < 0)] = UNRESOLVED
    return out


def match_start(model: RegionModel, loc: Location, joints: np.ndarray, field: str = "start.joints") -> int:
    """The working mode (index) whose configuration of point 0 has these joints.

    Angular joints compare modulo 2 pi, others (the 3-RPR's leg lengths) as they are. Raises
    QueryError when the joints are not a valid, non-singular configuration of that point.
    """
    q = np.asarray(joints, dtype=float).reshape(-1)
    if len(q) != model.mechanism.n_legs:
        raise QueryError(field, f"needs {model.mechanism.n_legs} joint values")
    if not np.isfinite(q).all():
        raise QueryError(field, "joint values must be finite numbers")
    diff = loc.joints[0] - q[None]  # (modes, legs)
    diff = np.abs(np.where(angular_joints(model.mechanism), np.angle(np.exp(1j * diff)), diff))
    close = loc.valid[0] & np.all(diff < 1e-6, axis=1)
    if not close.any():
        raise QueryError(
            field, "not a regular configuration (within joint limits, off singularities) of the first point"
        )
    return int(np.flatnonzero(close)[0])
