"""Compiled kernels of motion plans (numba): the discrete timing of a joint path
(`plan_timing.time_plan`), the walk of straight segments through the lookup table
(`plan_straight`), A* over an aspect's cell graph (`plan_graph.CellGraph.astar`), the channel
cover test of a taut path (`plan_path._covered`). Imported on first use.

The timing is chosen on the plan's points themselves, so its bounds are the checker's rules,
proven term by term rather than checked after. Within a section (between two stops, at rest at
both), let knot k have path speed sd_k (x_k = sd_k^2) along the chord length s, velocity
v_k = w_k sd_k with w_k the chord direction through its neighbours (a convex combination of its
two chords' directions u_{k-1}, u_k), and let sd^2 be linear in s between knots (dt_k =
2 ds_k / (sd_k + sd_{k+1})). Then, per joint j:
- the mean velocity over chord k is u_k (sd_k + sd_{k+1}) / 2, and |v_k| <= max(|u_{k-1}|, |u_k|) sd_k:
  both within vmax when x_k <= (vmax / |u|)^2 for the chords at knot k;
- the mean acceleration over chord k, (v_{k+1} - v_k) / dt_k, is
  w_{k+1} (x_{k+1} - x_k) / (2 ds_k) + (w_{k+1} - w_k) sd_k (sd_k + sd_{k+1}) / (2 ds_k),
  at most |w_{k+1}| |x_{k+1} - x_k| / (2 ds_k) + c_k max(x_k, x_{k+1}), c_k = |w_{k+1} - w_k| / ds_k:
  within amax when that bound is (with c_k x <= amax at both knots);
- each knot's acceleration is the mean acceleration of its chord (the last knot's: the chord
  before), so within amax too.
The largest x under those bounds, from rest to rest, is a forward pass (the larger end of a chord
speeding up is its far one) and a backward pass (slowing down): the bound of each chord is then
met in whichever direction it goes. A section of two knots is rest to rest in closed form
(bang-bang). Repeated points (no motion) take their knot's time and state.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ..compiled import kernel


@kernel
def _two_knots(dq: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> float:
    """Rest to rest over one chord: sigma accelerating at 4 / T^2 for T / 2, then decelerating
    (mean velocity dq / T, peak 2 dq / T, never at a knot): the least T within both limits."""
    t = 0.0
    for j in range(len(dq)):
        t = max(t, 2.0 * math.sqrt(abs(dq[j]) / amax[j]), 2.0 * abs(dq[j]) / vmax[j])
    return t


@kernel
def _after(t: float, dt: float) -> float:
    """t + dt rounded up until the rounded step is at least dt."""
    out = t + dt
    while out - t < dt:
        out = np.nextafter(out, np.inf)
    return out


@kernel
def _reach(x: float, w: np.ndarray, c: np.ndarray, ds: float, amax: np.ndarray) -> float:
    """The largest y >= x with |w_j| (y - x) / (2 ds) + c_j y <= amax_j for every joint (the
    mean acceleration's bound over a chord whose larger end is y; y >= x holds as c_j x <= amax_j)."""
    y = np.inf
    for j in range(len(w)):
        a = abs(w[j]) / (2.0 * ds)
        if a + c[j] > 0.0:
            y = min(y, (amax[j] + a * x) / (a + c[j]))
    return y


@kernel
def _section(
    q: np.ndarray, rows: np.ndarray, vmax: np.ndarray, amax: np.ndarray, begin: float,
    t_out: np.ndarray, v_out: np.ndarray, a_out: np.ndarray,
) -> None:
    """Times (from `begin`), velocities and accelerations of the distinct knots q[rows] of one
    section. Each time step is at least the one the bounds were proven for, as rounded times
    give it (a longer step only lowers the means)."""
    m = len(rows) - 1
    dof = q.shape[1]
    if m == 1:
        dq = q[rows[1]] - q[rows[0]]
        t1 = _two_knots(dq, vmax, amax)
        t_out[0], t_out[1] = begin, _after(begin, t1)
        for j in range(dof):
            v_out[0, j] = v_out[1, j] = 0.0
            a_out[0, j] = 4.0 * dq[j] / t1**2
            a_out[1, j] = -a_out[0, j]
        return
    ds = np.empty(m)
    u = np.empty((m, dof))
    for k in range(m):
        acc = 0.0
        for j in range(dof):
            d = q[rows[k + 1], j] - q[rows[k], j]
            u[k, j] = d
            acc += d * d
        ds[k] = math.sqrt(acc)
        for j in range(dof):
            u[k, j] /= ds[k]
    w = np.empty((m + 1, dof))
    for j in range(dof):
        w[0, j], w[m, j] = u[0, j], u[m - 1, j]
    for k in range(1, m):
        for j in range(dof):
            w[k, j] = (q[rows[k + 1], j] - q[rows[k - 1], j]) / (ds[k - 1] + ds[k])
    c = np.empty((m, dof))
    for k in range(m):
        for j in range(dof):
            c[k, j] = abs(w[k + 1, j] - w[k, j]) / ds[k]
    cap = np.full(m + 1, np.inf)
    for k in range(m):  # chord k caps both its knots
        for j in range(dof):
            if u[k, j] != 0.0:
                lim = (vmax[j] / abs(u[k, j])) ** 2
                cap[k], cap[k + 1] = min(cap[k], lim), min(cap[k + 1], lim)
            if c[k, j] > 0.0:
                lim = amax[j] / c[k, j]
                cap[k], cap[k + 1] = min(cap[k], lim), min(cap[k + 1], lim)
    cap[0] = cap[m] = 0.0
    x = cap.copy()
    for k in range(m):  # speeding up along chord k: x_{k+1} the larger
        x[k + 1] = min(x[k + 1], _reach(x[k], w[k + 1], c[k], ds[k], amax))
    for k in range(m - 1, -1, -1):  # slowing down along it: x_k the larger
        x[k] = min(x[k], _reach(x[k + 1], w[k + 1], c[k], ds[k], amax))
    sd = np.sqrt(np.maximum(x, 0.0))
    t_out[0] = begin
    for k in range(m):
        t_out[k + 1] = _after(t_out[k], 2.0 * ds[k] / (sd[k] + sd[k + 1]))
    for k in range(m + 1):
        for j in range(dof):
            v_out[k, j] = w[k, j] * sd[k] if 0 < k < m else 0.0
    for k in range(m):
        dt = t_out[k + 1] - t_out[k]
        for j in range(dof):
            a_out[k, j] = (v_out[k + 1, j] - v_out[k, j]) / dt
    for j in range(dof):
        a_out[m, j] = a_out[m - 1, j]


@kernel
def discrete_timing(
    q: np.ndarray, stops: np.ndarray, vmax: np.ndarray, amax: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, velocities, accelerations) of every point of q (n, dof), at rest at each stop
    (stops[0] and stops[-1] set), sections timed one after the other; a point repeating the
    previous one takes its time and state."""
    n, dof = q.shape
    times, vel, acc = np.zeros(n), np.zeros((n, dof)), np.zeros((n, dof))
    begin, i0 = 0.0, 0
    rows = np.empty(n, dtype=np.int64)
    for i1 in range(1, n):
        if not stops[i1]:
            continue
        m = 0
        rows[0] = i0
        for i in range(i0 + 1, i1 + 1):
            moved = False
            for j in range(dof):
                moved = moved or q[i, j] != q[rows[m], j]
            if moved:
                m += 1
                rows[m] = i
        kt, kv, ka = np.zeros(m + 1), np.zeros((m + 1, dof)), np.zeros((m + 1, dof))
        if m >= 1:
            _section(q, rows[: m + 1], vmax, amax, begin, kt, kv, ka)
        else:
            kt[0] = begin
        k = 0
        for i in range(i0, i1 + 1):
            while k < m and rows[k + 1] <= i:
                k += 1
            times[i] = kt[k]
            for j in range(dof):
                vel[i, j], acc[i, j] = kv[k, j], ka[k, j]
        begin = times[i1]
        i0 = i1
    return times, vel, acc


@kernel
def walk_pieces(
    p0: np.ndarray, p1: np.ndarray, cells: np.ndarray, blocks: np.ndarray, side: int, shift: int, first: int,
    offset: int, index: np.ndarray, level: np.ndarray, depth: int, box_lo: np.ndarray, box_hi: np.ndarray,
    periodic: np.ndarray, accept: np.ndarray, ahead_cells: float, gap: float, max_steps: int, max_pieces: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """paving.walk's walk of each segment p0[i] -> p1[i] through one sheet's leaves, read from the
    lookup table (`lookup.Table`: raster cells from `first`, global ids less `offset`), that also
    hands back what it crossed outside accepted leaves: status per segment (1 covered by accepted
    leaves, 0 covered once its pieces are proven, -1 not: no leaf, a step the walk cannot make,
    too many steps or pieces) and per segment up to max_pieces parameter intervals [t0, t1] (the
    runs of other leaves it crossed, merged where they touch), the rest of each row NaN."""
    k, dim = p0.shape
    n = 1 << depth
    fine, block = (1 << shift) - 1, 1 << shift
    status = np.ones(k, dtype=np.int8)
    t0s, t1s = np.full((k, max_pieces), np.nan), np.full((k, max_pieces), np.nan)
    width = box_hi - box_lo
    probe, wrapped = np.empty(dim), np.empty(dim)
    for i in range(k):
        d = p1[i] - p0[i]
        ahead = np.inf
        for a in range(dim):
            if d[a] != 0.0:
                ahead = min(ahead, ahead_cells * width[a] / n / abs(d[a]))
        if not ahead < np.inf:
            ahead = 0.0
        t, pieces = 0.0, 0
        for _ in range(max_steps):
            s = min(t + ahead, 1.0)
            inside = True
            for a in range(dim):
                probe[a] = p0[i, a] + s * d[a]
                w = probe[a]
                if periodic[a]:
                    w = box_lo[a] + (probe[a] - box_lo[a]) % width[a]
                wrapped[a] = w
                inside = inside and box_lo[a] <= w <= box_hi[a]
            if not inside:
                status[i] = -1
                break
            flat_c = flat_f = 0
            for a in range(dim):
                c = min(max(math.floor((wrapped[a] - box_lo[a]) / width[a] * n), 0), n - 1)
                flat_c, flat_f = flat_c * side + (c >> shift), flat_f * block + (c & fine)
            leaf = cells[first + flat_c]
            if leaf < -1:
                leaf = blocks[(-2 - leaf) * block**dim + flat_f]
            if leaf < 0:
                status[i] = -1
                break
            leaf -= offset
            size = 1.0 / (1 << level[leaf])
            enter, leave, held = -np.inf, np.inf, True
            for a in range(dim):
                slop = gap * (1.0 + max(abs(p0[i, a]), abs(p1[i, a])))
                lo = box_lo[a] + index[leaf, a] * size * width[a] + (probe[a] - wrapped[a]) - slop
                hi = lo + size * width[a] + 2.0 * slop
                if d[a] == 0.0:
                    held = held and lo <= p0[i, a] <= hi
                else:
                    ta, tb = (lo - p0[i, a]) / d[a], (hi - p0[i, a]) / d[a]
                    enter, leave = max(enter, min(ta, tb)), min(leave, max(ta, tb))
            if not (held and enter <= t and leave > t):
                status[i] = -1
                break
            if not accept[leaf]:
                if pieces > 0 and t1s[i, pieces - 1] == t:
                    t1s[i, pieces - 1] = min(leave, 1.0)
                elif pieces == max_pieces:
                    status[i] = -1
                    break
                else:
                    t0s[i, pieces], t1s[i, pieces] = t, min(leave, 1.0)
                    pieces += 1
                status[i] = 0
            t = leave
            if t >= 1.0:
                break
        if t < 1.0 and status[i] >= 0:
            status[i] = -1  # too many steps
    return status, t0s, t1s


@kernel
def astar_rows(
    indptr: np.ndarray, indices: np.ndarray, weight: np.ndarray, src: int, dst: int, h: np.ndarray
) -> np.ndarray:
    """plan_graph.CellGraph.astar with nothing blocked, compiled: the same heap of (f, g, node)
    with the same float sums, so the same pops in the same order and the same path (an empty
    array when there is none)."""
    n = indptr.shape[0] - 1
    best = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    best[src] = 0.0
    heap = [(h[src], 0.0, np.int64(src))]
    while len(heap) > 0:
        _, g, u = heapq.heappop(heap)
        if u == dst:
            path = [u]
            while path[-1] != src:
                path.append(parent[path[-1]])
            out = np.empty(len(path), dtype=np.int64)
            for k in range(len(path)):
                out[k] = path[len(path) - 1 - k]
            return out
        if done[u]:
            continue
        done[u] = True
        for e in range(indptr[u], indptr[u + 1]):
            v = np.int64(indices[e])
            if done[v]:
                continue
            cost = g + weight[e]
            if cost < best[v]:
                best[v] = cost
                parent[v] = u
                heapq.heappush(heap, (cost + h[v], cost, v))
    return np.zeros(0, dtype=np.int64)


@kernel
def covered_pairs(
    lo: np.ndarray, hi: np.ndarray, first: np.ndarray, last: np.ndarray, points: np.ndarray, i: np.ndarray,
    j: np.ndarray, gap: float,
) -> np.ndarray:  # fmt: skip
    """Whether segment points[i[m]] -> points[j[m]] lies in the union of the channel's boxes
    min(first) .. max(last) of its ends (those with finite bounds: inside leaves), each widened by
    gap (1 + max |coordinate|): the boxes' parameter intervals [enter, leave], clipped to [0, 1],
    sorted by enter, cover [0, 1] with no gap. The same float operations as plan_path's numpy
    version of it (tests/test_plan_edges.py), so the same answers."""
    k, dim = i.shape[0], points.shape[1]
    out = np.zeros(k, dtype=np.bool_)
    for m in range(k):
        a, b = i[m], j[m]
        start, stop = min(first[a], first[b]), max(last[a], last[b])
        width = max(stop - start + 1, 1)
        enters, leaves = np.empty(width), np.empty(width)
        count = 0
        for c_at in range(start, stop + 1):
            c = min(max(c_at, 0), lo.shape[0] - 1)
            finite = True
            for x in range(dim):
                finite = finite and math.isfinite(lo[c, x])
            if not finite:
                continue
            enter, leave = -np.inf, np.inf
            for x in range(dim):
                p, q = points[a, x], points[b, x]
                slop = gap * (1.0 + max(abs(p), abs(q)))
                blo, bhi = lo[c, x] - slop, hi[c, x] + slop
                d = q - p
                if d != 0.0:
                    ta, tb = (blo - p) / d, (bhi - p) / d
                    e, f = min(ta, tb), max(ta, tb)
                elif blo <= p <= bhi:
                    e, f = -np.inf, np.inf
                else:
                    e, f = np.inf, -np.inf
                enter, leave = max(enter, e), min(leave, f)
            enter, leave = max(enter, 0.0), min(leave, 1.0)
            if enter <= leave:
                enters[count], leaves[count] = enter, leave
                count += 1
        if count == 0:
            continue
        order = np.argsort(enters[:count])
        if enters[order[0]] > 0.0:
            continue
        reach, ok = leaves[order[0]], True
        for r in range(1, count):
            if enters[order[r]] > reach:
                ok = False
                break
            reach = max(reach, leaves[order[r]])
        out[m] = ok and reach >= 1.0
    return out
