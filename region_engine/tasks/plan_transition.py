"""Through a branch change: to the transition configuration T on one leg's serial singularity,
the working mode changed there (same pose, same joints), and on into the next aspect.

No cell enclosure can prove a segment that ends on a singularity (a box around its end is
always undecided there), so the segment E -> T is proven by two facts together:
- a box B around T whose enclosures, in both sheets, prove what a transition cell needs
  (labels.transition_sign): only that leg's reach undecided, every other condition proven over
  the reachable part of B, det A of the transition's sign in both sheets. So every pose of B
  the leg reaches is a valid configuration of both working modes, with that sign;
- the mechanism's `reach_on_segment`: the leg reaches every pose of E -> T (a closed-form
  argument on the leg's platform point, mechanisms/rr_leg.py).
E lies in B, a little way from T toward where the leg reaches, and is linked to each aspect's
cells like any configuration (locate.anchor). The boxes tried shrink from the model's finest
cell (where find_transitions found T) to 1/64 of it (where refine.py found it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mechanisms.mechanism import Mechanism, WorkingMode
from ..paving.certify import certify_segments
from ..paving.labels import transition_sign
from ..regions.model import RegionModel
from ..regions.transitions import SNAP, Transition
from .locate import anchor
from .plan_cells import aspect_cells, cached
from .plan_path import End, PlanError

BOX_LEVELS = 7  # boxes around T: the finest cell, then halved down to 1/64 of it
INTO = 0.4  # E's distance from T, in half-widths of the box, toward where the leg reaches


@dataclass(frozen=True)
class Crossing:
    """A proven branch change: T (`point`, `joints` in both modes), and E near T, valid in both
    sheets, with E -> T proven in each; `before` / `after`: how E reaches the aspects' cells."""

    point: np.ndarray
    joints: np.ndarray
    before: End
    after: End


def _into_reach(mech: Mechanism, point: np.ndarray, leg: int, scale: np.ndarray) -> np.ndarray:
    """Unit direction (position axes only) in which the leg's reach margin grows at `point`: a
    heuristic for where E goes (what is proven is checked after)."""
    dim = len(point)
    grad = np.zeros(dim)
    for d in range(min(2, dim)):
        h = np.zeros(dim)
        h[d] = 1e-7 * scale[d]
        up, down = mech.reach_margin(np.stack([point + h, point - h]), leg)[:, 0]
        grad[d] = (up - down) / (2 * h[d])
    norm = np.linalg.norm(grad)
    return grad / norm if norm > 0 else grad


def _valid(mech: Mechanism, pose: np.ndarray, mode: WorkingMode, sign: int) -> bool:
    ik = mech.inverse_kinematics(pose[None], mode)
    if not ik.valid[0]:
        return False
    det = mech.det_a(pose[None], ik.joints)[0]
    return bool(np.sign(det) == sign and abs(det) > mech.det_tolerance)


def crossing(model: RegionModel, t: Transition) -> Crossing:
    """The proven branch change of transition t (oriented: t.a is the aspect left); found once per
    model and transition, then kept (PlanError when there is none, also kept)."""
    found = cached(model, ("crossing", t.a, t.b), lambda: _crossing_or_reason(model, t))
    if isinstance(found, str):
        raise PlanError(found)
    return found


def _crossing_or_reason(model: RegionModel, t: Transition) -> Crossing | str:
    try:
        return _crossing(model, t)
    except PlanError as e:
        return str(e)


def _ends(model: RegionModel, t: Transition, before: np.ndarray, after: np.ndarray) -> tuple[End | None, End | None]:
    """How the poses next to T, `before` (valid in t.a's sheet) and `after` (in t.b's), reach the
    cells of aspects t.a and t.b (locate.anchor); None for a side that reaches another aspect."""
    sheets = np.array([model.aspects[t.a].sheet, model.aspects[t.b].sheet])
    sign = model.aspects[t.a].sign
    aspect, leaf, end = anchor(model, np.stack([before, after]), sheets, np.array([sign, sign]))
    out: list[End | None] = []
    for k, (asp, pose) in enumerate(((t.a, before), (t.b, after))):
        if aspect[k] != asp:
            out.append(None)
            continue
        node = int(aspect_cells(model, asp).node(leaf[k : k + 1])[0])
        out.append(End(pose, node, None if np.array_equal(end[k], pose) else end[k]))
    return out[0], out[1]


def _face_end(model: RegionModel, t: Transition, side: int, pose: np.ndarray) -> End | None:
    """How E (`pose`, valid in that side's sheet) reaches its aspect's cells where locate's local
    check found no link (E in a transition cell that the aspect's inside leaves only touch): a
    certified segment (paving.certify) from E to F, the centre of what E's leaf shares with such a
    leaf L (a face, an edge or a corner), nearest first; F lies in L's closed box, so the plan goes
    on from L's cells."""
    a = t.a if side == 0 else t.b
    asp = model.aspects[a]
    tree, mode, sign = model.trees[asp.sheet], model.modes[asp.sheet], asp.sign
    cell = int(tree.locate(pose[None])[0])
    if cell < 0:
        return None
    cells = aspect_cells(model, a)
    near = np.unique(tree.around(int(tree.level[cell]), tree.index[[cell]], diagonal=True)[:, 1])
    near = near[(cells.node(near) >= 0) & cells.accept[near]]
    if len(near) == 0:
        return None
    lo, hi = tree.bounds(np.array([cell]))
    llo, lhi = tree.bounds(near)
    flo, fhi = np.maximum(llo, lo), np.minimum(lhi, hi)  # the closed boxes' common part
    near, face = near[np.all(flo <= fhi, axis=1)], 0.5 * (flo + fhi)[np.all(flo <= fhi, axis=1)]
    order = np.argsort(np.linalg.norm(face - pose, axis=1))  # (across a periodic seam: left out)
    near, face = near[order], face[order]
    ok = certify_segments(model.mechanism, mode, sign, np.repeat(pose[None], len(face), axis=0), face)
    if not ok.any():
        return None
    i = int(np.argmax(ok))
    return End(pose, int(cells.node(near[i : i + 1])[0]), face[i])


def _crossing(model: RegionModel, t: Transition) -> Crossing:
    mech = model.mechanism
    before, after = model.aspects[t.a], model.aspects[t.b]
    w, v, sign = model.modes[before.sheet], model.modes[after.sheet], before.sign
    point = np.asarray(t.point, dtype=float)
    joints = np.asarray(t.joints, dtype=float)
    lo, hi = model.box
    if hasattr(mech, "reach_on_segment"):
        into = _into_reach(mech, point, t.leg, hi - lo)
        ik = mech.inverse_kinematics(point[None], w, tol=SNAP)  # T's configuration, as verified
        same = bool(np.allclose(ik.joints[0], joints, atol=1e-6))  # as transitions.py compares the sheets
        for lev in range(model.depth, model.depth + BOX_LEVELS):
            if not same or not into.any():
                break
            half = 0.5 * (hi - lo) / 2**lev
            box_lo, box_hi = (point - half)[None], (point + half)[None]
            proven = transition_sign(mech.enclose(box_lo, box_hi, w), mech.enclose(box_lo, box_hi, v), t.leg)[0]
            if proven != sign:
                continue
            near = point + INTO * half * into
            if not (mech.reach_on_segment(near[None], point[None], t.leg)[0] and _valid(mech, near, w, sign)
                    and _valid(mech, near, v, sign)):
                continue
            ends = list(_ends(model, t, near, near))
            for side in (0, 1):  # a side whose E reaches no cell of its aspect: to a face of its leaf
                if ends[side] is None:
                    ends[side] = _face_end(model, t, side, near)
            if ends[0] is not None and ends[1] is not None:
                return Crossing(point, joints, ends[0], ends[1])
    found = _through_fold(model, t)
    if found is not None:
        return found
    raise PlanError(
        f"the branch change of leg {t.leg + 1} at {list(t.point)} could not be proven along a segment "
        "(a join found in joint space, through a folded leg, has no such segment for this mechanism)"
    )


FOLD_STEPS = (2.0, 4.0, 1.0, 8.0)  # distances of E from the fold tried, in finest cells


def _through_fold(model: RegionModel, t: Transition) -> Crossing | None:
    """A branch change through a leg folded onto its base (B = A, a = b: the leg turns freely, no
    cell sees it; regions/folds.py found the join in joint space), for a mechanism with
    `fold_segments`: the plan passes straight through the fold, B moving along one line through A
    at the fold's orientation, so the folded leg's joint tends to the fold's theta = t from both
    sides (theta = delta - s arccos(r / 2a) -> delta - s pi / 2): E_w = F + r u(t + s_w pi / 2) in
    the mode left, E_v = F - r u(...) in the mode entered, each segment to F proven by the
    mechanism (the five-bar's and the 3-RRR's `fold_segments`, both rr_leg.prove_fold_segments)."""
    mech = model.mechanism
    prove = getattr(mech, "fold_segments", None)
    if prove is None:
        return None
    before, after = model.aspects[t.a], model.aspects[t.b]
    w, v, sign = model.modes[before.sheet], model.modes[after.sheet], before.sign
    point, joints = np.asarray(t.point, dtype=float), np.asarray(t.joints, dtype=float)
    lo, hi = model.box
    delta = joints[t.leg] + w[t.leg] * np.pi / 2
    way = np.zeros(len(point))
    way[:2] = np.cos(delta), np.sin(delta)
    for steps in FOLD_STEPS:
        r = steps * float((hi[0] - lo[0]) / 2**model.depth)
        near_w, near_v = point + r * way, point - r * way
        if not (prove(point, near_w[None], w, t.leg, sign)[0] and prove(point, near_v[None], v, t.leg, sign)[0]):
            continue
        if not (_valid(mech, near_w, w, sign) and _valid(mech, near_v, v, sign)):
            continue
        before_end, after_end = _ends(model, t, near_w, near_v)
        if before_end is not None and after_end is not None:
            return Crossing(point, joints, before_end, after_end)
    return None
