"""What a stronger boundary certificate could save (issue 11's 50x target), measured:

    python benchmarks/boundary_cells.py [--design innocenti] [--depth 8]

Walks the design's tree level by level, as `paving.tree.build_tree` does (one `mech.enclose`
call per level and working mode), under four rules for when an undecided (boundary) cell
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
  an upper estimate of any enclosure's success (the samples can miss a sign change).
For each rule: the cells evaluated (against the uniform grid of that depth), the boundary
leaves per level, and the certified inside volume the consumers of today's tree would see
(they read undecided leaves as unresolved bands, so a coarse leaf loses its valid part).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent.parent), str(Path(__file__).resolve().parent.parent / "tests")]
import reference3 as ref3  # noqa: E402

from region_engine import design_from_dict  # noqa: E402
from region_engine.mechanisms.intervals import sine_sign  # noqa: E402
from region_engine.mechanisms.mechanism import ALL, NONE, PARTIAL, CellEnclosure  # noqa: E402
from region_engine.mechanisms.planar3 import (  # noqa: E402
    cos_range,
    direction_range,
    distance_range,
    g_gradient,
    imul,
    sin_range,
)
from region_engine.mechanisms.three_rpr import ThreeRPR  # noqa: E402

DESIGNS = {"innocenti": ref3.INNOCENTI_3RPR, "rrr-symmetric": ref3.RRR_SYMMETRIC, "rrr-limited": ref3.RRR_LIMITED}
RULES = ("depth", "surface", "monotone", "nested", "nested, det ideal", "nested, det sampled")
SAMPLES = 5  # per axis, for "nested, det sampled"


def surface_kind(enc: CellEnclosure) -> np.ndarray:
    """-1: not crossed by one surface alone; leg i's limit: i; det A = 0 alone: 3."""
    reach = (enc.reach == ALL).all(axis=1)
    crossed = enc.limits == PARTIAL
    none = (enc.limits == NONE).any(axis=1)
    one_leg = reach & ~none & (crossed.sum(axis=1) == 1) & (enc.det_sign != 0)
    det_only = reach & ~none & (crossed.sum(axis=1) == 0) & (enc.det_sign == 0)
    return np.where(one_leg, np.argmax(crossed, axis=1), np.where(det_only, 3, -1))


def pose_gradients(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Intervals (k, 4, 3, 2) of the partial derivatives in (x, y, phi) of rho_1^2, rho_2^2,
    rho_3^2 and g over pose boxes (3-RPR kinematics, planar3's enclosures); for d rho_i^2 / dphi
    only its sign is kept: [1, 1], [-1, -1], [0, 0] when c_i = 0, or [-1, 1] when unproven. (Checked once against
    central differences at 10 random poses in each of 20,000 random boxes: no sign claimed
    wrongly, no value outside its interval.)"""
    plat, k = mech.plat, len(lo)
    out = np.zeros((k, 4, 3, 2))
    boxes = plat.attachment_boxes(lo, hi)
    psi = [direction_range(b_lo, b_hi, mech.bases[i])[:2] for i, (b_lo, b_hi) in enumerate(boxes)]
    grads = g_gradient(psi, lo[:, 2], hi[:, 2], plat)
    out[:, 3, 2] = np.stack(grads[3], axis=1)
    for i, (b_lo, b_hi) in enumerate(boxes):
        u_lo, u_hi = b_lo - mech.bases[i], b_hi - mech.bases[i]
        a_lo, a_hi = lo[:, 2] + plat.c_angle[i], hi[:, 2] + plat.c_angle[i]
        rx = [plat.c_norm[i] * v for v in cos_range(a_lo, a_hi)]  # R(phi) c_i
        ry = [plat.c_norm[i] * v for v in sin_range(a_lo, a_hi)]
        # d rho_i^2 = 2 u . du, u = O - A_i + R c_i: du/dx = (1, 0), du/dy = (0, 1), and
        # u . (J R c_i) = (R c_i) x (O - A_i) = |c_i| |O - A_i| sin(theta - phi - alpha_i)
        out[:, i, 0] = np.stack([2 * u_lo[:, 0], 2 * u_hi[:, 0]], axis=1)
        out[:, i, 1] = np.stack([2 * u_lo[:, 1], 2 * u_hi[:, 1]], axis=1)
        t_lo, t_hi, holds = direction_range(lo[:, :2], hi[:, :2], mech.bases[i])
        s = sine_sign(t_lo - a_hi, t_hi - a_lo)
        s[holds] = 0
        s = np.where(plat.c_norm[i] == 0, 0.0, s)  # c_i = 0: rho_i does not depend on phi
        out[:, i, 2] = np.where(plat.c_norm[i] == 0, 0.0, np.where(s[:, None] == 0, [-1.0, 1.0], s[:, None]))
        # psi_i = atan2(u): dpsi = (u x du) / rho^2
        r_lo, r_hi = distance_range(b_lo, b_hi, mech.bases[i])
        inv = (1.0 / r_hi**2, 1.0 / np.maximum(r_lo, 1e-300) ** 2)
        d1, d2 = imul(u_lo[:, 0], u_hi[:, 0], *rx), imul(u_lo[:, 1], u_hi[:, 1], *ry)
        for axis, part in enumerate(
            (
                imul(-u_hi[:, 1], -u_lo[:, 1], *inv),
                imul(u_lo[:, 0], u_hi[:, 0], *inv),
                imul(d1[0] + d2[0], d1[1] + d2[1], *inv),
            )
        ):
            term = imul(grads[i][0], grads[i][1], *part)
            out[:, 3, axis] += np.stack(term, axis=1)
    return out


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
    over the face its part retracts to (the valid part of a leg limit toward smaller rho^2;
    for det A = 0, the g > 0 part toward larger g and the g < 0 part toward smaller), and
    along the third over that face's edge. Each retraction slides the part along a monotone
    axis, so the part is connected if its image on the face is, down to an interval on the edge."""
    k = len(lo)
    rows = np.arange(k)
    found = np.zeros(k, dtype=bool)
    for order in itertools.permutations(range(3)):
        ok = np.ones(k, dtype=bool)
        for toward in (-1, 1):  # -1: the part where the function is smaller; +1: larger (det only)
            need = np.ones(k, dtype=bool) if toward < 0 else kind == 3
            b_lo, b_hi = lo.copy(), hi.copy()
            for stage, axis in enumerate(order):
                s = _signed(pose_gradients(mech, b_lo, b_hi)[rows, kind, axis])
                ok &= ~need | (s != 0)
                if stage < 2:
                    end = np.where((s > 0) == (toward < 0), b_lo[:, axis], b_hi[:, axis])
                    b_lo[:, axis] = b_hi[:, axis] = end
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


def nested_sampled_det(mech: ThreeRPR, lo: np.ndarray, hi: np.ndarray, chunk: int = 2000) -> np.ndarray:
    """`nested` for g, judged from central differences on a SAMPLES^3 grid of each cell."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    off = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    out = np.zeros(len(lo), dtype=bool)
    for start in range(0, len(lo), chunk):
        c_lo, width = lo[start : start + chunk], (hi - lo)[start : start + chunk]
        k = len(c_lo)
        poses = (c_lo[:, None, :] + off[None] * width[:, None, :]).reshape(-1, 3)
        step = np.repeat(1e-7 * width, len(off), axis=0)
        grid = (k,) + (SAMPLES,) * 3
        diffs = [_g_values(mech, poses + step * e) - _g_values(mech, poses - step * e) for e in np.eye(3)]
        d = np.stack([v.reshape(grid) for v in diffs], axis=1)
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


def walk(mech, depth: int, rule: str) -> dict[str, object]:
    lo0, hi0 = (np.asarray(b, dtype=float) for b in mech.workspace_box())
    n = len(lo0)
    kids = np.asarray(list(itertools.product((0, 1), repeat=n)), dtype=np.int64)
    evaluations, inside, per_level = 0, 0.0, np.zeros(depth + 1, dtype=np.int64)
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
            if rule != "depth" and lev < depth:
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
            per_level[lev] += int(stop.sum())
            split = undecided & ~stop
            index = (2 * index[split][:, None, :] + kids[None]).reshape(-1, n)
            if len(index) == 0:
                break
    return {"evaluations": evaluations, "boundary leaves per level": per_level.tolist(), "inside volume": inside}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--design", choices=sorted(DESIGNS), default="innocenti")
    ap.add_argument("--depth", type=int, default=8)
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


if __name__ == "__main__":
    main()
