"""What a stronger boundary certificate could save (issue 11's 50x target), measured:

    python benchmarks/boundary_cells.py [--design innocenti] [--depth 8]

Walks the design's tree level by level, as `paving.tree.build_tree` does (one `mech.enclose`
call per level and working mode), under these rules for when an undecided (boundary) cell
stops being split:
- "depth": at the deepest level only (the engine's tree);
- "surface": also when one smooth surface alone crosses it: one joint's limit with det A's sign
  proven, or det A = 0 with every joint within its limits (every leg reaching);
- "monotone" (3-RPR only): "surface", and the surface's function is proven monotone along each
  of x, y and phi over the cell (interval enclosures of its partial derivatives: for a leg
  limit, of rho_i^2; for det A = 0, of g through the chain rule). Only there is the valid part
  of the cell a connected lower set, decided pose by pose from two corner values: the
  certificate a consumer could read instead of finer cells;
- "nested" (3-RPR only): "surface", and monotone along one axis over the cell, a second over
  the face its part slides to, the third over that face's edge (`nested` says why that is
  enough for a connected part);
- "nested, det ideal" (a bound, not a certificate): "nested" for the leg limits, and every
  det-only cell counted as certified, as a perfect enclosure of g's derivatives could at best;
- "nested, det sampled" (an estimate, not a certificate): "nested" for the leg limits, and a
  det-only cell counted as certified where g's derivatives sampled on a 5^3 grid of the cell
  (faces and edges: its end planes and lines) satisfy "nested": what g's own shape allows, so
  an upper estimate of any enclosure's success (the samples can miss a sign change);
- "multi" (3-RPR only): any undecided cell with every leg reaching, where every constraint
  active over it (rho_i >= lo_i, rho_i <= hi_i, s g > 0) passes `nested_multi` for each sign s
  of det A present: cells crossed by two or three surfaces too, not only by one;
- "multi, det sampled" (an estimate, not a certificate): "multi" with g's derivative signs
  judged from the 5^3 samples as for "nested, det sampled", the legs' from intervals.
For each rule: the cells evaluated (against the uniform grid of that depth), the boundary
leaves per level, and the certified inside volume the consumers of today's tree would see
(they read undecided leaves as unresolved bands, so a coarse leaf loses its valid part).
`--check N` then flood-fills a 6^3 pose grid in N random cells certified by each rule from
"monotone" on (but "nested, det ideal", a bound), and in N undecided cells it split (a control:
the fill does find several parts there); `counterexample` runs "nested" on a depth-5 cell crossed
by leg 3's lower limit whose valid part is in two pieces (certified before "nested" knew which
limit crosses).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

sys.path[:0] = [str(Path(__file__).resolve().parent.parent), str(Path(__file__).resolve().parent.parent / "tests")]
import reference3 as ref3  # noqa: E402

from region_engine import design_from_dict  # noqa: E402
from region_engine.mechanisms.mechanism import ALL, NONE, PARTIAL, CellEnclosure  # noqa: E402
from region_engine.mechanisms.three_rpr import ThreeRPR  # noqa: E402
from region_engine.mechanisms.three_rpr_parts import (  # noqa: E402
    DET,
    constraint_status,
    pose_gradients,
    status_of,
    valid_side,
)

DESIGNS = {"innocenti": ref3.INNOCENTI_3RPR, "rrr-symmetric": ref3.RRR_SYMMETRIC, "rrr-limited": ref3.RRR_LIMITED}
RULES = ("depth", "surface", "monotone", "nested", "nested, det ideal", "nested, det sampled", "multi",
         "multi, det sampled")  # fmt: skip
CHECKED = ("monotone", "nested", "nested, det sampled", "multi", "multi, det sampled")  # --check ("det ideal": a bound)
SAMPLES = 5  # per axis, for "nested, det sampled" and "multi, det sampled"
CHECK_SAMPLES = 6  # per axis, for --check


def surface_kind(enc: CellEnclosure) -> np.ndarray:
    """-1: not crossed by one surface alone; leg i's limit: i; det A = 0 alone: 3."""
    reach = (enc.reach == ALL).all(axis=1)
    crossed = enc.limits == PARTIAL
    none = (enc.limits == NONE).any(axis=1)
    one_leg = reach & ~none & (crossed.sum(axis=1) == 1) & (enc.det_sign != 0)
    det_only = reach & ~none & (crossed.sum(axis=1) == 0) & (enc.det_sign == 0)
    return np.where(one_leg, np.argmax(crossed, axis=1), np.where(det_only, 3, -1))


def _signed(g: np.ndarray) -> np.ndarray:
    """+1 / -1 where a derivative's interval proves it >= 0 / <= 0 (a weakly monotone function
    keeps a lower set a lower set), else 0."""
    return np.where(g[..., 0] >= 0, 1, np.where(g[..., 1] <= 0, -1, 0))


def monotone(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """Cells whose surface function (kind: leg 0-2's rho^2, or 3 for g) has each partial
    derivative in (x, y, phi) of one proven sign over the cell."""
    g = pose_gradients(mech, lo, hi)[np.arange(len(lo)), kind]
    return (_signed(g) != 0).all(axis=1)


def nested(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """Weaker, and enough for a connected valid part decided from corner values: for some
    order of the axes, the function is monotone along the first over the cell, along the second
    over the face its part retracts to, and along the third over that face's edge. The part is
    {f_c <= 0} for `valid_side`'s f_c: for a leg, of the one limit crossing the cell (rho_i >=
    lo_i retracts toward larger rho_i^2, rho_i <= hi_i toward smaller; a cell crossed by both
    limits of its leg is not certified); for det A = 0, both parts, g > 0 toward larger g and
    g < 0 toward smaller. Each retraction slides the part along a monotone axis, so the part is
    connected if its image on the face is, down to an interval on the edge."""
    k = len(lo)
    rows, leg = np.arange(k), np.minimum(kind, 2)
    legs, _, _ = constraint_status(mech, lo, hi)
    lower, upper = legs[rows, 2 * leg] == PARTIAL, legs[rows, 2 * leg + 1] == PARTIAL
    column = np.where(kind == 3, DET, 2 * leg + upper)
    found = np.zeros(k, dtype=bool)
    for order in itertools.permutations(range(3)):
        ok = (kind == 3) | (lower != upper)
        for s in (1, -1):  # the part where s g > 0 (det only; a leg's f_c does not depend on s)
            need, sign = (np.ones(k, dtype=bool) if s > 0 else kind == 3), np.full(k, s)
            b_lo, b_hi = lo.copy(), hi.copy()
            for stage, axis in enumerate(order):
                d = _signed(valid_side(pose_gradients(mech, b_lo, b_hi)[:, :, axis], sign)[rows, column])
                ok &= ~need | (d != 0)
                if stage < 2:  # toward smaller f_c
                    b_lo[:, axis] = b_hi[:, axis] = np.where(d > 0, b_lo[:, axis], b_hi[:, axis])
        found |= ok
    return found


def _g_values(mech: ThreeRPR, poses: np.ndarray) -> np.ndarray:
    _, u, _ = mech._legs(poses)
    rho = np.hypot(u[..., 0], u[..., 1])
    return mech.det_a(poses, rho) / rho.prod(axis=1)


def _take_end(samples: np.ndarray, dim: int, end: np.ndarray) -> np.ndarray:
    """samples (k, 3, q, ...) at index end[k] along grid dimension `dim`."""
    ax = 2 + dim
    shape = (*samples.shape[:ax], 1, *samples.shape[ax + 1 :])
    idx = np.broadcast_to(end.reshape((-1,) + (1,) * (samples.ndim - 1)), shape)
    return np.take_along_axis(samples, idx, axis=ax).squeeze(ax)


def _grid_offsets(n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    return np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)


def _g_derivative_samples(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(k, 3, S, S, S): central differences of g along x, y, phi on a SAMPLES^3 grid of each
    cell (ends included, so a face's samples are the grid's end plane)."""
    off, width = _grid_offsets(SAMPLES), hi - lo
    poses = (lo[:, None, :] + off[None] * width[:, None, :]).reshape(-1, 3)
    step = np.repeat(1e-7 * width, len(off), axis=0)
    grid = (len(lo),) + (SAMPLES,) * 3
    diffs = [_g_values(mech, poses + step * e) - _g_values(mech, poses - step * e) for e in np.eye(3)]
    return np.stack([v.reshape(grid) for v in diffs], axis=1)


def nested_sampled_det(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, chunk: int = 2000) -> np.ndarray:
    """`nested` for g, judged from central differences on a SAMPLES^3 grid of each cell."""
    out = np.zeros(len(lo), dtype=bool)
    for start in range(0, len(lo), chunk):
        d = _g_derivative_samples(mech, lo[start : start + chunk], hi[start : start + chunk])
        k = len(d)
        for order in itertools.permutations(range(3)):
            ok = np.ones(k, dtype=bool)
            for toward in (-1, 1):
                part, dims = d, [0, 1, 2]
                for stage, axis in enumerate(order):
                    v = part[:, axis].reshape(k, -1)
                    pos, neg = (v >= 0).all(axis=1), (v <= 0).all(axis=1)
                    ok &= pos | neg
                    if stage < 2:
                        part = _take_end(part, dims.index(axis), np.where(pos == (toward > 0), SAMPLES - 1, 0))
                        dims.remove(axis)
            out[start : start + chunk] |= ok
    return out


def nested_multi(
    mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, active: np.ndarray, sign: np.ndarray, d_g: np.ndarray | None = None
) -> np.ndarray:
    """`nested` for the valid part {f_c <= 0 for every constraint c active over the cell} of
    sign `sign` (k,) of det A, `active` (k, 7) as `status_of`'s PARTIAL. For some axis order: along
    the first axis every active f_c is monotone over the cell with the same sign, so moving toward
    the face where all decrease keeps every valid pose valid and the part retracts (along segments
    within it) onto that face; the same along the second axis over the face, for the constraints
    still active there (an interval enclosure on the face may prove one satisfied, or one violated:
    then the part is empty); on the face's edge, each still active f_c monotone along the third,
    in either direction, makes each valid set a prefix or suffix of the edge and their
    intersection an interval. Each retraction is a deformation within the part, so the part is
    connected. d_g: g's derivative samples (`_g_derivative_samples`), judged in place of its
    intervals (an estimate, not a certificate)."""
    k = len(lo)
    found = np.zeros(k, dtype=bool)
    grad0 = pose_gradients(mech, lo, hi)
    for order in itertools.permutations(range(3)):
        b_lo, b_hi, act, part, dims = lo.copy(), hi.copy(), active.copy(), d_g, [0, 1, 2]
        ok, empty = np.ones(k, dtype=bool), np.zeros(k, dtype=bool)
        for stage, axis in enumerate(order):
            if stage:
                status = status_of(mech, b_lo, b_hi, sign)
                empty |= ok & (act & (status == NONE)).any(axis=1)
                act &= status != ALL
            grad = grad0 if stage == 0 else pose_gradients(mech, b_lo, b_hi)
            d = valid_side(grad[:, :, axis], sign)
            if part is not None:
                v = part[:, axis].reshape(k, -1)
                g_lo, g_hi = v.min(axis=1), v.max(axis=1)
                d[:, DET] = np.where(sign[:, None] > 0, np.stack([-g_hi, -g_lo], 1), np.stack([g_lo, g_hi], 1))
            up, down = (~act | (d[..., 0] >= 0)), (~act | (d[..., 1] <= 0))  # f_c weakly increasing / decreasing
            if stage == 2:
                ok &= (up | down).all(axis=1)
                break
            to_lo = up.all(axis=1)  # every active f_c decreases toward the low face
            ok &= to_lo | down.all(axis=1)
            b_lo[:, axis] = b_hi[:, axis] = np.where(to_lo, b_lo[:, axis], b_hi[:, axis])
            if part is not None:
                part = _take_end(part, dims.index(axis), np.where(to_lo, 0, SAMPLES - 1))
                dims.remove(axis)
        found |= ok | empty
    return found


def certify_multi(
    mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, sampled: bool = False, chunk: int = 4000
) -> np.ndarray:
    """Undecided cells with every leg reaching whose valid part of each sign of det A present
    passes `nested_multi` (both signs where det A's sign is undecided: two parts)."""
    out = np.zeros(len(lo), dtype=bool)
    for start in range(0, len(lo), chunk):
        c_lo, c_hi = lo[start : start + chunk], hi[start : start + chunk]
        legs, det, reach = constraint_status(mech, c_lo, c_hi)
        d_g = None
        if sampled:  # where g is undecided (elsewhere it is not active: left 0)
            d_g, g_rows = np.zeros((len(c_lo), 3) + (SAMPLES,) * 3), reach & (det == 0)
            d_g[g_rows] = _g_derivative_samples(mech, c_lo[g_rows], c_hi[g_rows])
        ok = reach.copy()
        for s in (1, -1):
            rows = np.flatnonzero(reach & (det != -s))
            if len(rows) == 0:
                continue
            sign = np.full(len(rows), s)
            active = np.concatenate([legs[rows] == PARTIAL, (det[rows] == 0)[:, None]], axis=1)
            got = nested_multi(mech, c_lo[rows], c_hi[rows], active, sign, None if d_g is None else d_g[rows])
            ok[rows] &= got
        out[start : start + chunk] = ok
    return out


def _sampled(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """rho (k, n^3, 3) and det A (k, n^3) on an n^3 grid of each cell (ends included)."""
    poses = (lo[:, None, :] + _grid_offsets(n)[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    _, u, _ = mech._legs(poses)
    rho = np.hypot(u[..., 0], u[..., 1])
    return rho.reshape(len(lo), n**3, 3), mech.det_a(poses, rho).reshape(len(lo), n**3)


def valid_parts(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, n: int = CHECK_SAMPLES) -> np.ndarray:
    """(k, 2): how many 6-connected parts the valid poses of det A > 0 and of det A < 0 form on
    an n^3 grid of each cell. Where `nested` or `nested_multi` holds, each axis line of the grid
    toward the chosen face (then edge) stays valid from a valid sample on, so the grid's valid set
    is connected too: more than one part in a certified cell is a bug."""
    rho, det = _sampled(mech, lo, hi, n)
    inside = ((rho >= mech.joint_limits[:, 0]) & (rho <= mech.joint_limits[:, 1])).all(axis=2)
    cells = (np.sign(det) * inside).reshape((len(lo),) + (n,) * 3)
    return np.array([[ndimage.label(cell == s)[1] for s in (1, -1)] for cell in cells])


def crossed_constraints(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, n: int = CHECK_SAMPLES) -> np.ndarray:
    """(k,): how many of the 7 constraints (6 leg limits, det A's sign) both hold and fail among
    the n^3 samples of each cell."""
    rho, det = _sampled(mech, lo, hi, n)
    held = np.concatenate([rho >= mech.joint_limits[:, 0], rho <= mech.joint_limits[:, 1], (det > 0)[..., None]], 2)
    return (held.any(axis=1) & ~held.all(axis=1)).sum(axis=1)


def walk(mech, depth: int, rule: str) -> dict[str, object]:
    lo0, hi0 = (np.asarray(b, dtype=float) for b in mech.workspace_box())
    n = len(lo0)
    kids = np.asarray(list(itertools.product((0, 1), repeat=n)), dtype=np.int64)
    evaluations, inside, per_level = 0, 0.0, np.zeros(depth + 1, dtype=np.int64)
    kept: dict[str, list[np.ndarray]] = {"certified": [], "split": []}  # boxes (k, 2, 3), rules in CHECKED
    for mode in mech.modes:
        index = np.zeros((1, n), dtype=np.int64)
        for lev in range(depth + 1):
            size = (hi0 - lo0) / 2**lev
            lo = lo0 + index * size
            enc = mech.enclose(lo, lo + size, mode)
            evaluations += len(index)
            empty = (enc.reach == NONE).any(axis=1) | (enc.limits == NONE).any(axis=1)
            full = (enc.reach == ALL).all(axis=1) & (enc.limits == ALL).all(axis=1) & (enc.det_sign != 0)
            inside += float(full.sum() * np.prod(size))
            undecided = ~empty & ~full
            stop = np.zeros(len(index), dtype=bool) if lev < depth else undecided.copy()
            if rule.startswith("multi") and lev < depth:
                rows = np.flatnonzero(undecided)
                stop[rows] = certify_multi(mech, lo[rows], lo[rows] + size, sampled=rule.endswith("sampled"))
            elif rule != "depth" and lev < depth:
                kind = surface_kind(enc)
                stop = undecided & (kind >= 0)
                if rule != "surface":
                    certify = monotone if rule == "monotone" else nested
                    got = certify(mech, lo[stop], lo[stop] + size, kind[stop])
                    det = kind[stop] == 3
                    if rule == "nested, det ideal":
                        got |= det
                    elif rule == "nested, det sampled":
                        got[det] = nested_sampled_det(mech, lo[stop][det], lo[stop][det] + size)
                    stop[stop] = got
            if rule in CHECKED and lev < depth:
                kept["certified"].append(np.stack([lo[stop], lo[stop] + size], axis=1))
                kept["split"].append(np.stack([lo[undecided & ~stop], lo[undecided & ~stop] + size], axis=1))
            per_level[lev] += int(stop.sum())
            split = undecided & ~stop
            index = (2 * index[split][:, None, :] + kids[None]).reshape(-1, n)
            if len(index) == 0:
                break
    out: dict[str, object] = {"evaluations": evaluations, "boundary leaves per level": per_level.tolist(),
                              "inside volume": inside}  # fmt: skip
    if rule in CHECKED:
        out.update({key: np.concatenate(v) if v else np.zeros((0, 2, 3)) for key, v in kept.items()})
    return out


def check(mech: ThreeRPR, boxes: np.ndarray, n: int, seed: int = 0) -> str:
    """`valid_parts` over n random boxes (k, 2, 3): how many have a sign whose valid samples form
    more than one part, and how many are crossed (samples valid and invalid) by two or more
    constraints, so that the check is not vacuous."""
    pick = boxes[np.random.default_rng(seed).choice(len(boxes), size=min(n, len(boxes)), replace=False)]
    parts = valid_parts(mech, pick[:, 0], pick[:, 1])
    crossed = crossed_constraints(mech, pick[:, 0], pick[:, 1])
    return (f"{int((parts > 1).any(axis=1).sum())} of {len(pick)} with a sign in more than one part "
            f"({int((crossed >= 2).sum())} crossed by two or more constraints in the samples)")  # fmt: skip


def counterexample(mech: ThreeRPR) -> str:
    """`nested` on the Innocenti design's depth-5 cell [-22, -20] x [-2, 0] x [-pi/4, -3 pi/16]
    (leg 3's lower limit alone crosses it), and the pieces of its valid part on n^3 grids."""
    lo0, hi0 = (np.asarray(b, dtype=float) for b in mech.workspace_box())
    lo = lo0 + np.array([[5, 15, 12]]) * (hi0 - lo0) / 32
    hi = lo + (hi0 - lo0) / 32
    kind = surface_kind(mech.enclose(lo, hi, mech.modes[0]))
    limit = ("lower", "upper")[int(constraint_status(mech, lo, hi)[0][0, 2 * kind[0] + 1] == PARTIAL)]
    pieces = [int(valid_parts(mech, lo, hi, n).max()) for n in (6, 12, 24, 48)]
    return (f"depth-5 cell {np.round(lo[0], 3).tolist()} to {np.round(hi[0], 3).tolist()}, crossed by leg "
            f"{int(kind[0]) + 1}'s {limit} limit: certified {bool(nested(mech, lo, hi, kind)[0])}, valid part in "
            f"{pieces} pieces at 6^3, 12^3, 24^3, 48^3")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--design", choices=sorted(DESIGNS), default="innocenti")
    ap.add_argument("--depth", type=int, default=8)
    ap.add_argument("--check", type=int, default=2000, help="cells flood-filled per rule in CHECKED (0: none)")
    args = ap.parse_args()
    mech = design_from_dict(DESIGNS[args.design])
    grid = len(mech.modes) * 8**args.depth
    print(f"{args.design}: {len(mech.modes)} working mode(s), depth {args.depth}, uniform grid {grid} cells")
    for rule in RULES:
        if rule not in ("depth", "surface") and not isinstance(mech, ThreeRPR):
            print(f"{rule}: the 3-RPR's certificate only")
            continue
        t = time.perf_counter()
        out = walk(mech, args.depth, rule)
        ev = int(out["evaluations"])  # type: ignore[call-overload]
        print(f"{rule}: {ev} cells evaluated ({grid / ev:.1f}x fewer than the grid), "
              f"boundary leaves per level {out['boundary leaves per level']}, "
              f"inside volume {out['inside volume']:.1f} ({time.perf_counter() - t:.1f} s)")  # fmt: skip
        if rule == "nested" and args.design == "innocenti":
            print(f"  counterexample: {counterexample(mech)}")
        if rule in CHECKED:
            cert, split = np.asarray(out["certified"]), np.asarray(out["split"])
            legs, det, _ = constraint_status(mech, cert[:, 0], cert[:, 1])
            several = int(((legs == PARTIAL).sum(axis=1) + (det == 0) >= 2).sum())
            print(f"  {len(cert)} certified leaves, {several} with two or more constraints undecided")
            if args.check:
                print(f"  flood fill of {CHECK_SAMPLES}^3 samples, certified: {check(mech, cert, args.check)}")
                print(f"  control, undecided cells split: {check(mech, split, args.check)}")


if __name__ == "__main__":
    main()
