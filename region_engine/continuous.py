"""Continuous tasks (paper, section 4): is a curve tracked inside one aspect?

Per working mode, [0, 1] is cut at the curve's breaks and bisected: a t-interval whose
curve box the cell enclosure proves inside(+) or inside(-) is tracked; one it proves
outside fails; an undecided one is halved until 1e-9 wide, then judged by exact
evaluation. Nothing is stepped over: every part of the curve is covered by a proof or
by a failure located to 1e-9 in t. When no aspect tracks the whole curve, the fewest
pieces (greedy interval cover) and the stops between them are reported.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from .curves import Curve
from .errors import QueryError
from .labels import INSIDE_NEG, INSIDE_POS, OUTSIDE, label_cells
from .locate import locate, match_start
from .mechanism import NONE, PARTIAL, mode_name, sign_name
from .model import RegionModel

T_TOL = 1e-9
GAP = 4 * T_TOL  # pieces closer than this in t touch
MAX_LIVE = 20_000  # undecided intervals per round (all modes) before giving up on a mode
MAX_ROUNDS = 80
UNREACHABLE, SERIAL, PARALLEL, LIMIT = "unreachable", "serial-singularity", "parallel-singularity", "joint-limit"


@dataclass(frozen=True)
class Tracked:
    """A maximal t-interval tracked by one working mode, in one aspect (-1 if unresolved)."""

    mode: int
    t0: float
    t1: float
    sign: int
    aspect: int


@dataclass(frozen=True)
class Failure:
    mode: int
    t0: float
    t1: float
    reason: str
    leg: int | None
    exact: bool = False  # the reason comes from exact evaluation, not from an enclosure


def _exact_reason(model: RegionModel, curve: Curve, s: int, ts: np.ndarray) -> tuple[str, int | None] | None:
    """Why the configuration of mode s fails at some of the times ts, or None if it holds at all."""
    mech = model.mechanism
    pts = curve.at(ts)
    ik = mech.inverse_kinematics(pts, model.modes[s])
    margin = mech.reach_margin(pts)
    out = margin < 0
    if out.any():
        return UNREACHABLE, int(np.argmax(out.any(axis=0)))
    if not ik.reach.all():
        return SERIAL, int(np.argmax(~ik.reach.all(axis=0)))
    if not ik.in_limits.all():
        return LIMIT, int(np.argmax(~ik.in_limits.all(axis=0)))
    det = mech.det_a(pts, ik.joints)
    if (det == 0).any() or len(np.unique(np.sign(det))) > 1:
        return PARALLEL, None
    return None


def _enclosure_reason(reach: np.ndarray, limits: np.ndarray, det_sign: int) -> tuple[str, int | None]:
    if (reach == NONE).any():
        return UNREACHABLE, int(np.argmax(reach == NONE))
    if (limits == NONE).any():
        return LIMIT, int(np.argmax(limits == NONE))
    if (reach == PARTIAL).any():
        return SERIAL, int(np.argmax(reach == PARTIAL))
    if (limits == PARTIAL).any():
        return LIMIT, int(np.argmax(limits == PARTIAL))
    return PARALLEL, None


def track(model: RegionModel, curve: Curve) -> tuple[list[Tracked], list[Failure]]:
    """Tracked intervals and failures of every working mode along the curve."""
    mech = model.mechanism
    w = len(model.modes)
    b = curve.breaks
    mode = np.repeat(np.arange(w), len(b) - 1)
    t0 = np.tile(b[:-1], w)
    t1 = np.tile(b[1:], w)
    good: list[tuple[int, float, float, int]] = []
    failures: list[Failure] = []
    for _ in range(MAX_ROUNDS):
        if len(mode) == 0:
            break
        lo, hi = curve.box(t0, t1)
        split = np.zeros(len(mode), dtype=bool)
        for s in np.unique(mode):
            g = np.flatnonzero(mode == s)
            enc = mech.enclose(lo[g], hi[g], model.modes[s])
            lab = label_cells(enc)
            for i in g[(lab == INSIDE_POS) | (lab == INSIDE_NEG)]:
                good.append((int(s), float(t0[i]), float(t1[i]), 1 if lab[g == i][0] == INSIDE_POS else -1))
            for k in np.flatnonzero(lab == OUTSIDE):
                i = g[k]
                reason, leg = _enclosure_reason(enc.reach[k], enc.limits[k], int(enc.det_sign[k]))
                failures.append(Failure(int(s), float(t0[i]), float(t1[i]), reason, leg))
            undecided = np.flatnonzero(lab == 3)
            tiny = (t1[g[undecided]] - t0[g[undecided]]) <= T_TOL
            for k in undecided[tiny]:
                i = g[k]
                found = _exact_reason(model, curve, int(s), np.array([t0[i], 0.5 * (t0[i] + t1[i]), t1[i]]))
                reason, leg = found or _enclosure_reason(enc.reach[k], enc.limits[k], int(enc.det_sign[k]))
                failures.append(Failure(int(s), float(t0[i]), float(t1[i]), reason, leg, found is not None))
            split[g[undecided[~tiny]]] = True
        mode, t0, t1 = mode[split], t0[split], t1[split]
        if len(mode) > MAX_LIVE:  # a curve that runs along a singular set: stop proving, fail
            for s in np.unique(mode):
                g = np.flatnonzero(mode == s)
                if len(g) > MAX_LIVE // w:
                    for i in g:
                        failures.append(
                            Failure(int(s), float(t0[i]), float(t1[i]), *_give_up(model, curve, int(s), t0[i], t1[i]))
                        )
                    keep = mode != s
                    mode, t0, t1 = mode[keep], t0[keep], t1[keep]
        mid = 0.5 * (t0 + t1)
        mode, t0, t1 = np.concatenate([mode, mode]), np.concatenate([t0, mid]), np.concatenate([mid, t1])
    for s, a, c in zip(mode, t0, t1, strict=True):  # rounds exhausted: undecided is a failure
        failures.append(Failure(int(s), float(a), float(c), *_give_up(model, curve, int(s), a, c)))
    return _merge(model, curve, good), sorted(failures, key=lambda f: (f.mode, f.t0))


def _give_up(model: RegionModel, curve: Curve, s: int, a: float, c: float) -> tuple[str, int | None]:
    found = _exact_reason(model, curve, s, np.linspace(a, c, 5))
    return found or (PARALLEL, None)


def _merge(model: RegionModel, curve: Curve, good: list[tuple[int, float, float, int]]) -> list[Tracked]:
    """Join touching proven intervals of one mode and sign; find each one's aspect."""
    out: list[Tracked] = []
    for s in range(len(model.modes)):
        mine = sorted((g for g in good if g[0] == s), key=lambda g: g[1])
        runs: list[list[Any]] = []
        for _, a, c, sign in mine:
            if runs and runs[-1][3] == sign and a <= runs[-1][2]:
                runs[-1][2] = max(runs[-1][2], c)
                if c - a > runs[-1][5] - runs[-1][4]:
                    runs[-1][4:6] = [a, c]
            else:
                runs.append([s, a, c, sign, a, c])
        if not runs:
            continue
        probe = np.array([0.5 * (r[4] + r[5]) for r in runs])
        loc = locate(model, curve.at(probe))
        for r, aspect in zip(runs, loc.aspect[:, s], strict=True):
            out.append(Tracked(s, r[1], r[2], r[3], int(aspect)))
    return out


def _cover(tracked: list[Tracked], first: int | None) -> tuple[list[Tracked], float | None]:
    """Fewest tracked intervals covering [0, 1] (greedy), optionally starting in aspect `first`."""
    usable = [t for t in tracked if t.aspect >= 0]
    pieces: list[Tracked] = []
    pos = 0.0
    while pos < 1.0:
        cands = [t for t in usable if t.t0 <= pos + GAP and t.t1 > pos + GAP]
        if not pieces and first is not None:
            cands = [t for t in cands if t.aspect == first] or cands
        if not cands:
            return pieces, pos
        best = max(cands, key=lambda t: t.t1)
        pieces.append(best)
        pos = best.t1 if best.t1 < 1.0 - GAP else 1.0
    return pieces, None


def _fewest_pieces(
    model: RegionModel, tracked: list[Tracked], start_aspect: int | None
) -> tuple[list[Tracked], float | None]:
    """Fewest pieces whose stops are all possible (one R_j), else the fewest pieces at all."""
    regions = range(len(model.regions))
    if start_aspect is not None:
        regions = [int(model.region_of[start_aspect])]
    best: list[Tracked] | None = None
    for r in regions:
        mine = [t for t in tracked if t.aspect >= 0 and model.region_of[t.aspect] == r]
        pieces, uncovered = _cover(mine, start_aspect)
        if uncovered is None and (best is None or len(pieces) < len(best)):
            best = pieces
    if best is not None:
        return best, None
    return _cover(tracked, start_aspect)


def continuous(model: RegionModel, curve: Curve, samples: int = 11, start: Any = None) -> dict[str, Any]:
    if not 2 <= samples <= 1001:
        raise QueryError("samples", "must be between 2 and 1001")
    start_aspect = None
    if start is not None:
        loc0 = locate(model, curve.at(np.array([0.0])))
        s0 = match_start(model, loc0, start)
        start_aspect = int(loc0.aspect[0, s0])
        if start_aspect < 0:
            raise QueryError(
                "start.joints", "the start configuration is too close to a singularity to place in an aspect"
            )
    tracked, failures = track(model, curve)
    whole = [t for t in tracked if t.t0 == 0.0 and t.t1 == 1.0 and t.aspect >= 0]
    chosen = None
    if whole:
        chosen = next((t for t in whole if t.aspect == start_aspect), None) if start is not None else whole[0]
    modes = [_mode_report(model, s, tracked, failures) for s in range(len(model.modes))]
    ts = np.linspace(0.0, 1.0, samples)
    if chosen is not None:
        pieces, uncovered = [chosen], None
    else:
        pieces, uncovered = _fewest_pieces(model, tracked, start_aspect)
    witnesses = _witnesses(model, curve, ts, pieces)
    reconf = _reconfigurations(model, curve, pieces, start_aspect)
    result: dict[str, Any] = {
        "feasible": chosen is not None,
        "aspect": None,
        "region": None,
        "working_mode": None,
        "det_a_sign": None,
        "witnesses": witnesses,
        "modes": modes,
        "pieces": [{"t_start": p.t0, "t_end": p.t1, "aspect": model.aspects[p.aspect].id} for p in pieces],
        "reconfigurations": reconf,
        "diagnostics": {"uncovered_at": uncovered, "reason": None},
    }
    if chosen is not None:
        a = model.aspects[chosen.aspect]
        result.update(aspect=a.id, region=a.region, working_mode=mode_name(a.mode), det_a_sign=sign_name(a.sign))
    else:
        result["diagnostics"]["reason"] = (
            "no single aspect tracks the whole curve"
            if uncovered is None
            else f"no configuration tracks the curve near t = {uncovered:.9f}"
        )
    return result


def _mode_report(model: RegionModel, s: int, tracked: list[Tracked], failures: list[Failure]) -> dict[str, Any]:
    mine = sorted((t for t in tracked if t.mode == s), key=lambda t: t.t0)
    ok = bool(mine) and mine[0].t0 == 0.0 and mine[0].t1 == 1.0
    report: dict[str, Any] = {
        "working_mode": mode_name(model.modes[s]),
        "feasible": ok,
        "fails_at": None,
        "reason": None,
        "leg": None,
    }
    if ok:
        return report
    at = mine[0].t1 if mine and mine[0].t0 == 0.0 else 0.0
    fails = [f for f in failures if f.mode == s]
    if fails:
        # the failure at `at`; an exactly evaluated one just after it says more than an enclosure
        def gap(f: Failure) -> float:
            return f.t0 - at if f.t0 > at else at - f.t1 if f.t1 < at else 0.0

        near = [f for f in fails if gap(f) <= 1e-7]
        f = min(near or fails, key=lambda f: (not f.exact, gap(f), f.t0))
        # tracked intervals end at the first t not proven; an exact failure just after is where it fails
        at = max(at, f.t0) if f.exact else at
        report.update(fails_at=at, reason=f.reason, leg=None if f.leg is None else f.leg + 1)
    else:
        report.update(fails_at=at, reason=PARALLEL)
    return report


def _witnesses(model: RegionModel, curve: Curve, ts: np.ndarray, pieces: list[Tracked]) -> list[dict[str, Any]]:
    pts = curve.at(ts)
    loc = locate(model, pts)
    out = []
    for i, t in enumerate(ts):
        piece = next((p for p in pieces if p.t0 - GAP <= t <= p.t1 + GAP), None)
        joints = None
        if piece is not None and loc.valid[i, piece.mode]:
            joints = loc.joints[i, piece.mode].tolist()
        out.append({"t": float(t), "point": pts[i].tolist(), "joints": joints})
    return out


def _reconfigurations(
    model: RegionModel, curve: Curve, pieces: list[Tracked], start_aspect: int | None
) -> list[dict[str, Any]]:
    stops = []
    if start_aspect is not None and pieces and pieces[0].aspect != start_aspect:
        stops.append((0.0, start_aspect, pieces[0].aspect))
    for p, q in itertools.pairwise(pieces):
        t = 0.5 * (q.t0 + p.t1) if q.t0 < p.t1 - GAP else p.t1
        stops.append((t, p.aspect, q.aspect))
    out = []
    for t, a, b in stops:
        d = model.distance[a, b]
        out.append(
            {
                "t": float(t),
                "point": curve.at(np.array([t]))[0].tolist(),
                "from_aspect": model.aspects[a].id,
                "to_aspect": model.aspects[b].id,
                "possible": bool(np.isfinite(d)),
                "branch_changes": int(d) if np.isfinite(d) else None,
            }
        )
    return out
