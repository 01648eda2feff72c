"""The small interface every mechanism implements.

The cell tree, the labelling and the region graph only ever talk to a `Mechanism`:
inverse kinematics per working mode, the Jacobian terms (det A, the B_jj), joint
limits, and interval enclosures of the classifying functions over whole cells.
A working mode is one inverse-kinematic branch per leg, written as a tuple of +1/-1.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

WorkingMode = tuple[int, ...]

# Per-leg status of a condition over a whole cell.
ALL, PARTIAL, NONE = 2, 1, 0


def working_modes(n_legs: int) -> tuple[WorkingMode, ...]:
    """All working modes in the documented order: ++, +-, -+, -- (leg 1 first)."""
    return tuple(itertools.product((1, -1), repeat=n_legs))


def mode_name(mode: WorkingMode) -> str:
    return "".join("+" if s > 0 else "-" for s in mode)


def parse_mode(name: str) -> WorkingMode:
    if not name or any(c not in "+-" for c in name):
        raise ValueError(f"working mode must be a string of '+' and '-', got {name!r}")
    return tuple(1 if c == "+" else -1 for c in name)


def sign_name(sign: int) -> str:
    return "+" if sign > 0 else "-"


@dataclass(frozen=True)
class IKResult:
    """Exact inverse kinematics of many points in one working mode.

    `reach[i, j]`: leg j reaches point i strictly (not on its serial singularity);
    `in_limits[i, j]`: the joint lies within its limits; `joints` are normalised
    into the limit interval (lo <= q < lo + 2 pi) and are NaN where a leg cannot reach.
    """

    joints: np.ndarray
    reach: np.ndarray
    in_limits: np.ndarray
    violated: np.ndarray | None = None  # (k,) first violated free-configuration constraint, -1: free

    @property
    def valid(self) -> np.ndarray:
        """A configuration exists in this working mode with every joint in its limits (and is free)."""
        ok = self.reach.all(axis=1) & self.in_limits.all(axis=1)
        return ok if self.violated is None else ok & (self.violated < 0)


@dataclass(frozen=True)
class CellEnclosure:
    """What interval enclosures prove over whole cells (arrays over k cells).

    reach, limits: (k, legs) in {ALL, PARTIAL, NONE}; limits speaks of the
    reachable part of the cell. det_sign: (k,) +1 or -1 when det A has that strict
    sign over the reachable part of the cell, 0 when undecided. free (k,), when the
    mechanism has free-configuration constraints (constraints.py): ALL when every
    configuration of the cell within limits is free, NONE when none is; culprit (k,) the
    first constraint proven violated (or undecided), -1 when free.
    """

    reach: np.ndarray
    limits: np.ndarray
    det_sign: np.ndarray
    free: np.ndarray | None = None
    culprit: np.ndarray | None = None

    def take(self, rows: np.ndarray) -> CellEnclosure:
        """The enclosure of the cells `rows` (indices or a mask)."""
        free = None if self.free is None else self.free[rows]
        culprit = None if self.culprit is None else self.culprit[rows]
        return CellEnclosure(self.reach[rows], self.limits[rows], self.det_sign[rows], free, culprit)


@dataclass(frozen=True)
class ConstraintBoxes:
    """Interval enclosures, over k boxes of one working mode, of the functions whose signs make a
    configuration valid (paving/retraction.py reads them to prove a cell's valid parts connected).

    value (k, m, 2): intervals of f_c, c < m - 1, each valid where f_c >= 0 (`closed[c]`) or > 0;
    the last column is a positive multiple of det A (det A sign s: valid where s f > 0). grad
    (k, m, dim, 2) or None: intervals of the partial derivatives of each f_c, each up to a positive
    factor per box, column and axis (only their signs are read: a sign-only [1, 1] is fine; an
    unbounded or NaN bound means "not monotone"); over a degenerate box (a face), those of the
    restriction. extra (k,): ALL / PARTIAL / NONE of the validity conditions outside the columns
    (orientation limits, free configurations, what the columns assume, e.g. a leg away from its
    base); PARTIAL leaves the box unproven. A constraint a design does not have is a column with
    value [1, 1] and zero gradient (always satisfied)."""

    value: np.ndarray
    grad: np.ndarray | None
    extra: np.ndarray
    closed: np.ndarray


@dataclass(frozen=True)
class JointBridge:
    """A proven path of configurations through one leg's serial singularity, found in joint space.

    Every configuration on the path has det A of the strict sign `sign` and joints within
    limits, so both ends lie in one R_j. `via_point`, `via_joints`: a configuration on the path
    on leg `leg`'s serial singularity; `ends`: (working mode, point, joints) of the two ends,
    whose modes differ in `leg` only. The region layer places each end in its aspect.
    Bridges of one `family` (>= 0) have via configurations joined by a proven path of regular
    configurations too, so all their ends lie in one R_j (-1: no such claim).
    """

    leg: int
    sign: int
    via_point: tuple[float, ...]
    via_joints: tuple[float, ...]
    ends: tuple[tuple[WorkingMode, tuple[float, ...], tuple[float, ...]], ...]
    family: int = -1


class Mechanism(Protocol):
    """A fully parallel mechanism: n platform coordinates, n legs, two branches per leg."""

    kind: str
    dim: int
    n_legs: int
    joint_names: tuple[str, ...]
    joint_limits: np.ndarray  # (legs, 2), closed intervals in radians
    det_tolerance: float  # |det A| at or below this is a parallel singularity (rounding noise)
    periodic: tuple[bool, ...]  # per pose axis: a full-turn angle (the tree joins its two ends)
    # what the signs it reports mean (branch_sign, working_mode, det_a_sign, b_jj), in words
    sign_conventions: dict[str, str]
    # optional: `angular_joints: tuple[bool, ...]`, per joint: an angle (compared modulo 2 pi) or
    # not (a length); absent means every joint is an angle (see `angular_joints` below)

    @property
    def modes(self) -> tuple[WorkingMode, ...]: ...

    def workspace_box(self) -> tuple[np.ndarray, np.ndarray]:
        """A box that holds every reachable platform configuration."""
        ...

    def inverse_kinematics(self, points: np.ndarray, mode: WorkingMode, tol: float = 0.0) -> IKResult:
        """Exact IK; `tol` lets points up to tol beyond a serial singularity snap onto it."""
        ...

    def all_modes(self, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
        """IK in every working mode and det A of each configuration ((modes, k); NaN where
        no configuration). `ik_all_modes` below is the generic way; a mechanism may share work."""
        ...

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray: ...

    def b_diag(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray: ...

    def constraints(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """F(X, q), one residual per leg; zero on a true configuration."""
        ...

    def branch_signs(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """The working mode a configuration is in, as (k, legs) of +1/-1 (0 if singular)."""
        ...

    def reach_margin(self, points: np.ndarray, leg: int | None = None) -> np.ndarray:
        """(k, legs): > 0 where leg j reaches strictly, 0 on its serial singularity; with `leg`,
        (k, 1): that leg's column alone, the same values (bisections ask for one leg only)."""
        ...

    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> CellEnclosure:
        """Interval enclosures over the boxes [lo, hi] (each (k, dim))."""
        ...

    def describe(self) -> dict[str, Any]:
        """The design as data (the same shape the design file has)."""
        ...

    # optional: `fold_bridges(self, max_gap) -> list[JointBridge]`, joins that the workspace cells
    # cannot see (a leg whose singularity is a point, or a circle at most max_gap across)
    # optional: `constraint_boxes(self, lo, hi, mode, gradients=False) -> ConstraintBoxes` and
    # `constraint_margins(self, points, mode) -> (margin (k, m), valid_above (m,), invalid_below (m,))`:
    # each f_c at exact poses, as a function with the sign of f_c (the last column: det A itself),
    # a configuration valid for the IK where every margin exceeds valid_above and invalid where one is
    # at or below invalid_below. With them, paving/retraction.py proves undecided cells' valid parts
    # connected (labels.py: connected(...)), and such cells stay leaves.
    # optional: `valid_sign(self, points, mode) -> (k,) int8`, +1 / -1 where `mode` has a configuration
    # within limits (and free) with det A of that sign beyond det_tolerance, 0 else: what
    # inverse_kinematics and det_a give, worked out faster (the region layer checks poses with it)
    # optional: `enclose_modes(self, lo, hi, modes) -> CellEnclosure`, `enclose` with one working
    # mode per box (modes: (k, n_legs) signs), so certified segments of all modes take one call
    # (the parts' retractions a plan crosses them by, corner K and axis order, are the generic
    # proof's: paving.retraction.retractions, for every mechanism with constraint_boxes)
    # optional: `fold_segments(self, fold, ends, mode, leg, sign) -> (k,) bool`, straight segments
    # from a pose where leg `leg` is folded onto its base (a = b, where it turns freely) to ends[i],
    # proven regular in `mode` with det A of `sign` but for the fold (a plan through such a join)
    # optional: `reach_on_segment(self, p0, p1, leg) -> (k,) bool`, leg `leg` proven to reach every
    # pose of the straight segments p0[i] -> p1[i], its serial singularity included (a plan's
    # segment ending on a transition configuration, where cell enclosures cannot decide)


class ConstrainedMechanism(Mechanism, Protocol):
    """Optional: a mechanism with free-configuration constraints (obstacles, link collisions,
    passive limits; constraints.py). Its `enclose` ends with `free_constraints.enclose(...)` over
    `link_boxes`, and its IK fills `IKResult.violated` from `free_constraints.violated` over the
    point boxes of each configuration; the tree, labels and regions then need nothing else."""

    free_constraints: Any  # constraints.Constraints, or None when the design has none

    def link_boxes(self, lo: np.ndarray, hi: np.ndarray, mode: WorkingMode) -> Any:
        """constraints.LinkBoxes: the joint points and passive angles of every configuration
        over the cells [lo, hi] in this mode; exact (point boxes) when lo == hi."""
        ...


def link_points(mech: ConstrainedMechanism, points: np.ndarray, mode: WorkingMode) -> Any:
    """The point boxes of each pose's configuration in `mode`: the mechanism's own `link_points`
    where it has one (from its IK, the same points without the enclosures' padding), else
    link_boxes(points, points, mode)."""
    fast = getattr(mech, "link_points", None)
    return fast(points, mode) if fast is not None else mech.link_boxes(points, points, mode)


def pose_axes(mech: Mechanism) -> tuple[str, ...]:
    """Names of the pose coordinates: the mechanism's `pose_axes` (the Delta's x, y, z), else
    x, y and, for a planar 3-DOF design, phi."""
    return tuple(getattr(mech, "pose_axes", ("x", "y", "phi")[: mech.dim]))


def angular_joints(mech: Mechanism) -> np.ndarray:
    """(legs,) bool: which joints are angles, equal modulo 2 pi (default: all of them)."""
    flags = getattr(mech, "angular_joints", None)
    return np.ones(mech.n_legs, dtype=bool) if flags is None else np.asarray(flags, dtype=bool).reshape(mech.n_legs)


def ik_all_modes(mech: Mechanism, points: np.ndarray) -> tuple[list[IKResult], np.ndarray]:
    """Generic all-modes IK: one inverse_kinematics call per working mode."""
    iks = [mech.inverse_kinematics(points, m) for m in mech.modes]
    det = np.stack([np.where(ik.reach.all(axis=1), mech.det_a(points, np.nan_to_num(ik.joints)), np.nan) for ik in iks])
    return iks, det


def exact_sign(mech: Mechanism, poses: np.ndarray, mode: WorkingMode) -> np.ndarray:
    """+1 / -1: a configuration in `mode`, within limits, det A of that strict sign; 0: none
    (the mechanism's own `valid_sign` where it has one: the same answer, worked out faster)."""
    fast = getattr(mech, "valid_sign", None)
    if fast is not None:
        return fast(poses, mode)
    ik = mech.inverse_kinematics(poses, mode)
    d = mech.det_a(poses, np.nan_to_num(ik.joints))
    return np.where(ik.valid & (np.abs(d) > mech.det_tolerance), np.sign(d), 0).astype(np.int8)
