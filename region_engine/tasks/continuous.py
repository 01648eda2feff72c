"""Continuous tasks (paper, section 4): is a curve tracked inside one aspect?

Per working mode, [0, 1] is cut at the curve's breaks and bisected: a t-interval whose
curve box the cell enclosure proves inside(+) or inside(-) is tracked (never one where
the curve may be undefined, nor an ill-formed box); one it proves outside fails; an
undecided one is halved until 1e-9 wide, then judged by exact evaluation. Nothing is
stepped over: every part of the curve is covered by a proof or by a failure located to
1e-9 in t. A failure is `proven` when a violating point was found (exact IK, limits or
a det A sign change at points of the curve, or an enclosure proving the curve undefined);
otherwise it only says "not proven feasible here". When no aspect tracks the whole curve,
the fewest pieces (greedy interval cover) and the stops between them are reported.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import QueryError
from ..mechanisms.mechanism import NONE, PARTIAL, mode_name, sign_name
from ..paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, OUTSIDE, label_cells
from ..regions.model import RegionModel
from .curves import Curve
from .locate import locate, match_start
from .plan import plan_continuous, plan_limits, with_plan

T_TOL = 1e-9
GAP = 4 * T_TOL  # pieces closer than this in t touch
MAX_LIVE = 20_000  # undecided intervals per round (all modes) before giving up on a mode
MAX_ROUNDS = 80
BUDGET = 10.0  # seconds of bisection per curve
UNREACHABLE, SERIAL, PARALLEL, LIMIT = "unreachable", "serial-singularity", "parallel-singularity", "joint-limit"
OBSTACLE, COLLISION, PASSIVE = "obstacle", "link-collision", "passive-limit"  # free configurations (issue 12)
UNDEFINED = "undefined"  # the curve itself has no value there


@dataclass(frozen=True)
class Tracked:
    """A maximal t-interval tracked by one working mode with det A of one proven sign, in one
    aspect of that mode and sign (-1 if unresolved)."""

    mode: int
    t0: float
    t1: float
    sign: int
    aspect: int
    # the ends of the proven intervals it joins: the curve over [cuts[k], cuts[k + 1]] lies in one
    # box the enclosures prove inside (what a plan's chords along the curve rest on)
    cuts: tuple[float, ...] = ()


@dataclass(frozen=True)
class Failures:
    """Failed or unproven t-intervals, as arrays; reason indexes REASONS, leg -1 for none."""

    mode: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    reason: np.ndarray
    leg: np.ndarray  # for OBSTACLE, COLLISION, PASSIVE: the violated constraint's index instead
    exact: np.ndarray  # the reason comes from exact evaluation, not from an enclosure
    proven: np.ndarray  # a violating point was found: this mode surely fails there

    @staticmethod
    def join(parts: list[tuple[np.ndarray, ...]]) -> Failures:
        if not parts:
            empty = np.zeros(0)
            flag = empty.astype(bool)
            return Failures(empty.astype(int), empty, empty, empty.astype(int), empty.astype(int), flag, flag)
        cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
        return Failures(*cols)


REASONS = (UNREACHABLE, SERIAL, PARALLEL, LIMIT, UNDEFINED, OBSTACLE, COLLISION, PASSIVE)
_U, _S, _P, _L, _D = range(5)
_FREE = {OBSTACLE: 5, COLLISION: 6, PASSIVE: 7}


def _free_codes(mech: Any, culprit: np.ndarray) -> np.ndarray:
    """Reason code of each violated constraint index (-1: none)."""
    out = np.full(culprit.shape, -1)
    for c in np.unique(culprit[culprit >= 0]):
        out[culprit == c] = _FREE[mech.free_constraints.explain(int(c))["reason"]]
    return out


def _with_free(mech: Any, enc: Any, sel: np.ndarray, reason: np.ndarray, leg: np.ndarray, proven: bool) -> tuple:
    """Enclosure reasons of the cells `sel`, with a violated (proven) or undecided constraint
    where nothing else is outside (proven) or undecided (not proven)."""
    if enc.free is None:
        return reason, leg
    if proven:
        hit = (enc.free[sel] == NONE) & ~((enc.reach[sel] == NONE) | (enc.limits[sel] == NONE)).any(axis=1)
    else:
        hit = (enc.free[sel] == PARTIAL) & (reason == _P)
    culprit = enc.culprit[sel]
    return np.where(hit, _free_codes(mech, culprit), reason), np.where(hit, culprit, leg)


def _first_leg(mask: np.ndarray) -> np.ndarray:
    return np.where(mask.any(axis=1), np.argmax(mask, axis=1), -1)


def _exact_reasons(
    model: RegionModel, curve: Curve, s: int, ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Why mode s fails somewhere among the times ts (k, q): reason code or -1, leg, proven.

    The reason comes from exact evaluation at the points. It is proven when the enclosure
    of the curve's point at one of the times proves the failure: the curve undefined there,
    no configuration of this mode there (outside), or det A of opposite strict signs at two
    of the times (then it vanishes between them, or the mode fails otherwise on the way)."""
    mech = model.mechanism
    k, q = ts.shape
    pts = curve.at(ts.ravel())
    with np.errstate(invalid="ignore"):
        ik = mech.inverse_kinematics(pts, model.modes[s])
        out = (mech.reach_margin(pts) < 0).reshape(k, q, -1).any(axis=1)
        det_a = mech.det_a(pts, np.nan_to_num(ik.joints))
    serial = (~ik.reach).reshape(k, q, -1).any(axis=1)
    limit = (~ik.in_limits).reshape(k, q, -1).any(axis=1)
    det = np.where(np.abs(det_a) > mech.det_tolerance, np.sign(det_a), 0).reshape(k, q)
    parallel = (det == 0).any(axis=1) | (det.min(axis=1) != det.max(axis=1))
    reason = np.full(k, -1)
    leg = np.full(k, -1)
    if ik.violated is not None:  # the first sample whose configuration is not free
        bad = (ik.violated >= 0).reshape(k, q)
        first = ik.violated.reshape(k, q)[np.arange(k), np.argmax(bad, axis=1)]
        hit = bad.any(axis=1)
        reason = np.where(hit, _free_codes(mech, np.where(hit, first, -1)), reason)
        leg = np.where(hit, first, leg)
    for code, mask in ((_L, limit), (_S, serial), (_U, out)):  # later wins: unreachable first
        hit = mask.any(axis=1)
        reason = np.where(hit, code, reason)
        leg = np.where(hit, _first_leg(mask), leg)
    free = reason < 0
    reason = np.where(free & parallel, _P, reason)
    # proofs, from enclosures of the (real) curve points at these times
    box = curve.enclose(ts.ravel(), ts.ravel())
    ok = np.all(box.lo <= box.hi, axis=1) & np.isfinite(box.lo).all(axis=1) & np.isfinite(box.hi).all(axis=1)
    enc = mech.enclose(np.where(ok[:, None], box.lo, 0.0), np.where(ok[:, None], box.hi, 0.0), model.modes[s])
    lab = np.where(ok & ~box.maybe_undefined, label_cells(enc), BOUNDARY).reshape(k, q)
    undefined = box.undefined.reshape(k, q).any(axis=1)
    proven = undefined | (lab == OUTSIDE).any(axis=1)
    proven |= (lab == INSIDE_POS).any(axis=1) & (lab == INSIDE_NEG).any(axis=1)
    unexplained = proven & (reason < 0)  # the enclosure proves what rounding hid from the points
    e_reason, e_leg = _enclosure_reasons(
        enc.reach.reshape(k, q, -1).min(axis=1), enc.limits.reshape(k, q, -1).min(axis=1)
    )
    reason, leg = np.where(unexplained, e_reason, reason), np.where(unexplained, e_leg, leg)
    reason, leg = np.where(undefined, _D, reason), np.where(undefined, -1, leg)
    return reason, leg, proven


def _enclosure_reasons(reach: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    reason = np.full(len(reach), _P)
    leg = np.full(len(reach), -1)
    for code, mask in ((_L, limits == PARTIAL), (_S, reach == PARTIAL), (_L, limits == NONE), (_U, reach == NONE)):
        hit = mask.any(axis=1)
        reason = np.where(hit, code, reason)
        leg = np.where(hit, _first_leg(mask), leg)
    return reason, leg


def track(model: RegionModel, curve: Curve, seconds: float = BUDGET) -> tuple[list[Tracked], Failures]:
    """Tracked intervals and failures of every working mode along the curve.

    Past `seconds` the bisection stops: what is not proven yet is reported as failed."""
    deadline = time.monotonic() + seconds
    mech = model.mechanism
    w = len(model.modes)
    b = curve.breaks
    mode = np.repeat(np.arange(w), len(b) - 1)
    t0 = np.tile(b[:-1], w)
    t1 = np.tile(b[1:], w)
    good: list[tuple[np.ndarray, ...]] = []
    bad: list[tuple[np.ndarray, ...]] = []
    for _ in range(MAX_ROUNDS):
        if len(mode) == 0 or time.monotonic() > deadline:
            break
        boxes = curve.enclose(t0, t1)
        # a box proves nothing where the curve may be undefined, nor when it is ill-formed
        # (inverted, NaN or unbounded: never handed to the cell enclosure)
        formed = np.all((boxes.lo <= boxes.hi) & np.isfinite(boxes.lo) & np.isfinite(boxes.hi), axis=1)
        lo, hi = np.where(formed[:, None], boxes.lo, 0.0), np.where(formed[:, None], boxes.hi, 0.0)
        no_proof = boxes.maybe_undefined | ~formed
        split = np.zeros(len(mode), dtype=bool)
        present = np.unique(mode)
        per_box = getattr(mech, "enclose_modes", None)  # optional: every mode's boxes in one call
        every = per_box(lo, hi, np.asarray(model.modes)[mode]) if per_box is not None and len(present) > 1 else None
        for s in present:
            g = np.flatnonzero(mode == s)
            enc = every.take(g) if every is not None else mech.enclose(lo[g], hi[g], model.modes[s])
            lab = label_cells(enc)
            lab[no_proof[g] & (lab != OUTSIDE)] = BOUNDARY
            lab[~formed[g] | boxes.undefined[g]] = BOUNDARY
            proven = (lab == INSIDE_POS) | (lab == INSIDE_NEG)
            i = g[proven]
            good.append((mode[i], t0[i], t1[i], np.where(lab[proven] == INSIDE_POS, 1, -1)))
            out = lab == OUTSIDE
            reason, leg = _with_free(mech, enc, out, *_enclosure_reasons(enc.reach[out], enc.limits[out]), True)
            i = g[out]
            flags = np.zeros(len(i), dtype=bool)
            bad.append((mode[i], t0[i], t1[i], reason, leg, flags, ~flags))  # no configuration in the box
            nowhere = boxes.undefined[g]  # undefined at every t of the interval: a proof
            i = g[nowhere]
            flags = np.zeros(len(i), dtype=bool)
            bad.append((mode[i], t0[i], t1[i], np.full(len(i), _D), np.full(len(i), -1), flags, ~flags))
            undecided = (lab == BOUNDARY) & ~nowhere
            tiny = undecided & ((t1[g] - t0[g]) <= T_TOL)
            if tiny.any():
                i = g[tiny]
                ts = np.stack([t0[i], 0.5 * (t0[i] + t1[i]), t1[i]], axis=1)
                reason, leg, sure = _exact_reasons(model, curve, int(s), ts)
                e_reason, e_leg = _enclosure_reasons(enc.reach[tiny], enc.limits[tiny])
                e_reason, e_leg = _with_free(mech, enc, tiny, e_reason, e_leg, False)
                e_reason = np.where(boxes.maybe_undefined[i], _D, np.where(formed[i], e_reason, _P))
                e_leg = np.where(boxes.maybe_undefined[i] | ~formed[i], -1, e_leg)
                exact = reason >= 0
                reason, leg = np.where(exact, reason, e_reason), np.where(exact, leg, e_leg)
                bad.append((mode[i], t0[i], t1[i], reason, leg, exact, sure))
            split[g[undecided & ~tiny]] = True
        mode, t0, t1 = mode[split], t0[split], t1[split]
        if len(mode) > MAX_LIVE:  # a curve that runs along a singular set: stop proving, fail
            counts = np.bincount(mode, minlength=w)
            over = np.isin(mode, np.flatnonzero(counts > MAX_LIVE // w))
            bad.append(_give_up(model, curve, mode[over], t0[over], t1[over]))
            mode, t0, t1 = mode[~over], t0[~over], t1[~over]
        mid = 0.5 * (t0 + t1)
        mode, t0, t1 = np.concatenate([mode, mode]), np.concatenate([t0, mid]), np.concatenate([mid, t1])
    if len(mode):  # rounds or time exhausted: undecided is a failure
        bad.append(_give_up(model, curve, mode, t0, t1))
    return _merge(model, curve, good), Failures.join(bad)


def _give_up(
    model: RegionModel, curve: Curve, mode: np.ndarray, t0: np.ndarray, t1: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Failures for intervals left unproven: a reason and a proof where 5 points show one; else
    undefined where the curve's enclosure may be (a curve close to where it has no value, as
    sqrt near 0, needs ever finer pieces), a parallel singularity otherwise."""
    reason = np.full(len(mode), _P)
    leg = np.full(len(mode), -1)
    exact = np.zeros(len(mode), dtype=bool)
    proven = np.zeros(len(mode), dtype=bool)
    guess = np.where(curve.enclose(t0, t1).maybe_undefined, _D, _P) if len(mode) else reason
    for s in np.unique(mode):
        g = np.flatnonzero(mode == s)
        r, lg, sure = _exact_reasons(model, curve, int(s), np.linspace(t0[g], t1[g], 5, axis=1))
        reason[g] = np.where(r >= 0, r, guess[g])
        leg[g], exact[g], proven[g] = lg, r >= 0, sure
    return mode, t0, t1, reason, leg, exact, proven


def _merge(model: RegionModel, curve: Curve, good: list[tuple[np.ndarray, ...]]) -> list[Tracked]:
    """Join touching proven intervals of one mode and sign; find each one's aspect."""
    if not good:
        return []
    mode, t0, t1, sign = (np.concatenate(c) for c in zip(*good, strict=True))
    if len(mode) == 0:
        return []
    order = np.lexsort((t0, mode))
    mode, t0, t1, sign = mode[order], t0[order], t1[order], sign[order]
    new = np.ones(len(mode), dtype=bool)
    new[1:] = (mode[1:] != mode[:-1]) | (sign[1:] != sign[:-1]) | (t0[1:] > t1[:-1])
    run = np.cumsum(new) - 1
    first = np.flatnonzero(new)
    last = np.append(first[1:], len(mode)) - 1
    by_width = np.lexsort((-(t1 - t0), run))  # within each run, widest first
    widest = by_width[np.searchsorted(run[by_width], np.arange(len(first)))]
    probe = 0.5 * (t0[widest] + t1[widest])
    loc = locate(model, curve.at(probe))
    aspect = loc.aspect[np.arange(len(first)), mode[first]]
    # the run is proven in mode m with det A of one sign: only an aspect of that mode and sign
    # can be the one it tracks (a probe that rounding put elsewhere proves nothing)
    aspect = [
        int(a) if a >= 0 and model.aspects[a].mode == model.modes[m] and model.aspects[a].sign == sg else -1
        for a, m, sg in zip(aspect, mode[first], sign[first], strict=True)
    ]
    return [
        Tracked(int(mode[f]), float(t0[f]), float(t1[e]), int(sign[f]), int(a), _cuts(t0[f : e + 1], t1[f : e + 1]))
        for f, e, a in zip(first, last, aspect, strict=True)
    ]


def _cuts(t0: np.ndarray, t1: np.ndarray) -> tuple[float, ...]:
    return tuple(np.unique(np.concatenate([t0, t1])).tolist())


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


def continuous(
    model: RegionModel, curve: Curve, samples: int = 11, start: Any = None, seconds: float = BUDGET, plan: Any = None
) -> dict[str, Any]:
    """The answer; with `plan` (a request's plan object, {} for the default limits) also its motion
    plan along the curve in the tracking mode (plan.py), null as for point-to-point."""
    limits = None if plan is None else plan_limits(plan, model.mechanism.n_legs)
    begun = time.monotonic()
    result, chosen = _continuous(model, curve, samples, start, seconds)
    if limits is not None:  # the plan has what is left of the request's budget
        left = max(0.0, seconds - (time.monotonic() - begun))
        with_plan(result, lambda: plan_continuous(model, curve, chosen, result, limits, left) if chosen else None)
    return result


def _continuous(
    model: RegionModel, curve: Curve, samples: int, start: Any, seconds: float
) -> tuple[dict[str, Any], Tracked | None]:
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
    tracked, failures = track(model, curve, seconds)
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
        "diagnostics": {"uncovered_at": uncovered, "reason": None, "proven": None},
    }
    if chosen is not None:
        a = model.aspects[chosen.aspect]
        result.update(aspect=a.id, region=a.region, working_mode=mode_name(a.mode), det_a_sign=sign_name(a.sign))
        return result, chosen
    undefined = [m for m in modes if m["reason"] == UNDEFINED and m["proven"]]
    if undefined:
        at = undefined[0]["fails_at"]
        # exactly there when a piece starting there is proven undefined; else the proof only
        # stops there, close to where the curve has no value
        sure = bool((failures.proven & (failures.reason == REASONS.index(UNDEFINED)) & (failures.t0 == at)).any())
        reason = f"the curve is undefined {'at' if sure else 'near'} t = {at:.9f}"
    elif uncovered is None:
        reason = "no single aspect tracks the whole curve"
    else:
        reason = f"no configuration tracks the curve near t = {uncovered:.9f}"
    # infeasibility is proven when every working mode (so every aspect) is proven to fail
    proven = bool(undefined) or all(m["proven"] is True for m in modes)
    result["diagnostics"].update(reason=reason, proven=proven)
    return result, None


def _mode_report(model: RegionModel, s: int, tracked: list[Tracked], failures: Failures) -> dict[str, Any]:
    """First failure of mode s along the curve (where its proof of feasibility stops); `proven`
    when a violating point was found anywhere on the curve in this mode (it surely fails)."""
    mine = sorted((t for t in tracked if t.mode == s), key=lambda t: t.t0)
    ok = bool(mine) and mine[0].t0 == 0.0 and mine[0].t1 == 1.0
    report: dict[str, Any] = {
        "working_mode": mode_name(model.modes[s]),
        "feasible": ok,
        "fails_at": None,
        "reason": None,
        "leg": None,
        **dict.fromkeys(("obstacle", "link", "links", "passive")),  # set for the free-configuration reasons
        "proven": None,
    }
    if ok:
        return report
    at = mine[0].t1 if mine and mine[0].t0 == 0.0 else 0.0
    sel = np.flatnonzero(failures.mode == s)
    if len(sel) == 0:  # tracked in pieces whose sign or aspect changes: nothing found to prove it
        report.update(fails_at=at, reason=PARALLEL, proven=False)
        return report
    f0, f1 = failures.t0[sel], failures.t1[sel]
    gap = np.where(f0 > at, f0 - at, np.where(f1 < at, at - f1, 0.0))
    near = gap <= 1e-7
    pool = sel[near] if near.any() else sel
    pgap = gap[near] if near.any() else gap
    # the failure at `at`; a proven one, then an exactly evaluated one, just after it says more
    pick = pool[np.lexsort((failures.t0[pool], pgap, ~failures.exact[pool], ~failures.proven[pool]))[0]]
    if failures.exact[pick] or failures.proven[pick]:
        at = max(at, float(failures.t0[pick]))  # proven up to `at`; it fails exactly here
    leg, reason = int(failures.leg[pick]), REASONS[int(failures.reason[pick])]
    proven = bool(failures.proven[sel].any())  # a violating point anywhere: the mode surely fails
    if reason in _FREE:  # which obstacle and link, which pair of links, which passive angle
        report.update(model.mechanism.free_constraints.explain(leg), fails_at=at, proven=proven)
        return report
    report.update(fails_at=at, reason=reason, leg=None if leg < 0 else leg + 1, proven=proven)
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
