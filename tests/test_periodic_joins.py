"""The phi seam in the join steps of the aspects (regions/aspects.py `_joins` and `_refined_joins`,
regions/necks.py, regions/refine.py `_neighbourhood`): a periodic axis wraps in every step, so where
a full turn is cut ([-pi, pi], [0, 2 pi], ...) does not change the aspects.

Real designs: cutting the turn at -pi + s with s a multiple of pi / 2 gives the same cells (every
leaf's phi range is a leaf's of the other tree, rotated: checked), so each step's components must
agree exactly. Synthetic sheets (an inside set around phi = +-pi only, x and y ignored) pose the
case directly: a small component that only a join across the seam links to another.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import reference3 as ref

from region_engine import design_from_dict
from region_engine.mechanisms.mechanism import ALL, NONE, PARTIAL, CellEnclosure
from region_engine.paving.certify import certify_segments
from region_engine.paving.labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, OUTSIDE, label_cells
from region_engine.paving.tree import CellTree, build_tree, connected_components
from region_engine.regions import aspects
from region_engine.regions.refine import _neighbourhood

PI = np.pi
DESIGN = ref.RRR_SYMMETRIC  # full-turn phi, eight working modes with small components at depth 5
DEPTH = 5
ALIGNED = (0.0, PI, PI / 2, -PI / 2)  # cuts at -pi + s: the same cells (at levels >= 2)
NO_JOINS = np.zeros((0, 2), dtype=np.int64)


def _design(design: dict, shift: float) -> dict:
    return {**design, "orientation_limits": [-PI + shift, PI + shift]}


def _trees(design: dict, shift: float, depth: int):
    mech = design_from_dict(_design(design, shift))
    lo, hi = mech.workspace_box()
    classify = [lambda a, b, m=m: label_cells(mech.enclose(a, b, m)) for m in mech.modes]
    return mech, [build_tree(c, lo, hi, depth, mech.periodic) for c in classify]


def _classes(mech, trees) -> dict:
    """(mode, sign) -> sorted volumes of the components sheet_components gives."""
    out: dict = {}
    for mode, tree in zip(mech.modes, trees, strict=True):
        for sign, ids, _ in aspects.sheet_components(mech, mode, tree):
            out.setdefault((mode, sign), []).append(float(tree.volume(ids).sum()))
    return {k: sorted(v) for k, v in out.items()}


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(len(a[k]) == len(b[k]) and np.allclose(a[k], b[k], rtol=1e-9) for k in a)


@pytest.fixture(scope="module")
def aligned():
    return {s: _trees(DESIGN, s, DEPTH) for s in ALIGNED}


def test_aligned_cuts_give_the_same_cells(aligned):
    """The premise of exact agreement: the trees are one another's, phi indices rotated."""
    _, base = aligned[0.0]
    for s, (_, trees) in aligned.items():
        for t0, t in zip(base, trees, strict=True):
            turn = np.rint(s / (2 * PI) * 2.0 ** t.level.astype(float)).astype(np.int64)  # cells per level
            idx = t.index.astype(np.int64)
            idx[:, 2] = (idx[:, 2] + turn) % 2 ** t.level.astype(np.int64)
            mine = sorted(zip(t.level.tolist(), map(tuple, idx.tolist()), t.label.tolist(), strict=True))
            theirs = sorted(zip(t0.level.tolist(), map(tuple, t0.index.tolist()), t0.label.tolist(), strict=True))
            assert mine == theirs, s


@pytest.mark.parametrize("step", ["segments", "necks", "all"])
def test_each_join_step_gives_the_same_components_wherever_the_seam_is(aligned, monkeypatch, step):
    """The certified-segment joins alone ("segments": necks off), the neck joins alone ("necks")
    and both: the same components for every cut. Before the fix, `_joins` dropped neighbours
    across the seam: with the cut at 0 ([0, 2 pi]) two sheets kept a small component apart."""
    if step == "segments":
        monkeypatch.setattr(aspects, "neck_joins", lambda *a: NO_JOINS)
    if step == "necks":
        monkeypatch.setattr(aspects, "_joins", lambda *a: NO_JOINS)
    base = _classes(*aligned[0.0])
    for s, (mech, trees) in aligned.items():
        assert _same(_classes(mech, trees), base), (step, s)


def test_a_shifted_grid_gives_the_same_aspects():
    """A cut at -pi + s for s not a multiple of a cell (the 3-RPR of Innocenti, depth 5): other
    cells, the same aspects per class. Each aspect's inner volume V_in <= V <= V_in + B, B the sheet's
    boundary cells' volume (the aspect lies in its inside cells and boundary cells), so two cuts'
    volumes differ by at most the larger B."""
    mech, trees = _trees(ref.INNOCENTI_3RPR, 0.0, DEPTH)
    base = _classes(mech, trees)
    for s in (0.3, 1.0, -2.2):
        mech_s, trees_s = _trees(ref.INNOCENTI_3RPR, s, DEPTH)
        mine = _classes(mech_s, trees_s)
        assert {k: len(v) for k, v in mine.items()} == {k: len(v) for k, v in base.items()}, s
        band = max(t.volume(np.flatnonzero(t.label == BOUNDARY)).sum() for t in (trees[0], trees_s[0]))
        for k in base:
            assert np.all(np.abs(np.subtract(mine[k], base[k])) <= band), (s, k)


# ------------------------------------------------------------------ synthetic sheets
class SeamSheet:
    """Every configuration is inside(+) where cos(phi) < -1/2 (phi within pi / 3 of +-pi, modulo
    2 pi) and outside where cos(phi) > -1/2, whatever the other coordinates; phi is the last axis.
    Exact ranges of cos over a box's phi interval (shorter than 2 pi): the extremes are at the ends
    unless it holds a multiple of 2 pi (max 1) or an odd multiple of pi (min -1)."""

    n_legs = 1

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.periodic = (False,) * (dim - 1) + (True,)

    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode=()) -> CellEnclosure:
        a, b = np.asarray(lo)[:, -1], np.asarray(hi)[:, -1]
        holds_0 = 2 * PI * np.floor(b / (2 * PI)) >= a
        holds_pi = PI + 2 * PI * np.floor((b - PI) / (2 * PI)) >= a
        c_max = np.where(holds_0, 1.0, np.maximum(np.cos(a), np.cos(b)))
        c_min = np.where(holds_pi, -1.0, np.minimum(np.cos(a), np.cos(b)))
        limits = np.where(c_max < -0.5, ALL, np.where(c_min > -0.5, NONE, PARTIAL)).astype(np.int8)
        k = len(a)
        return CellEnclosure(np.full((k, 1), ALL, dtype=np.int8), limits[:, None], np.ones(k, dtype=np.int8))


def _uniform_tree(dim: int, depth: int, label_of) -> CellTree:
    """All leaves at `depth` over [0, 1]^(dim - 1) x [-pi, pi], phi periodic; label_of(index)."""
    n = 2**depth
    index = np.asarray(list(itertools.product(range(n), repeat=dim)), dtype=np.int64)
    box_lo = np.asarray([0.0] * (dim - 1) + [-PI])
    box_hi = np.asarray([1.0] * (dim - 1) + [PI])
    level = np.full(len(index), depth)
    return CellTree(box_lo, box_hi, depth, level, index, label_of(index), 0, (False,) * (dim - 1) + (True,))


def _seam_labels(index: np.ndarray, small: np.ndarray) -> np.ndarray:
    """16 layers in phi: a small inside(+) component in layer 1 (cells `small` of that layer),
    another component filling layer 14; layers 0, 15 and the rest of layer 1 boundary (the sheet
    holds them, these cells merely do not show it: pessimistic, allowed), layers 2 and 13 boundary
    (cos(phi) crosses -1/2 there), layers 3..12 outside. A join must cross phi = +-pi."""
    p = index[:, -1]
    lab = np.where((p >= 3) & (p <= 12), OUTSIDE, BOUNDARY).astype(np.int8)
    lab[p == 14] = INSIDE_POS
    lab[(p == 1) & small] = INSIDE_POS
    return lab


def _components(tree: CellTree) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    inside = np.flatnonzero((tree.label == INSIDE_POS) | (tree.label == INSIDE_NEG))
    local = np.full(len(tree.label), -1, dtype=np.int64)
    local[inside] = np.arange(len(inside))
    pairs = local[tree.touching(inside, diagonal=True)]
    pairs = pairs[(pairs >= 0).all(axis=1)]  # inside to inside (one label here)
    return inside, connected_components(len(inside), pairs), pairs


def test_a_small_component_is_joined_across_the_seam():
    """Layer 1's 2 x 2 cells are 3 layers from layer 14 across phi = +-pi, 13 the other way (beyond
    REACH). The join is the short segment: the centres' straight segment inside the box runs through
    phi = 0, outside the sheet, and fails."""
    mech = SeamSheet(3)
    tree = _uniform_tree(3, 4, lambda i: _seam_labels(i, np.isin(i[:, 0], (6, 7)) & np.isin(i[:, 1], (6, 7))))
    inside, comp, pairs = _components(tree)
    assert len(np.unique(comp)) == 2  # the cells alone: two components
    joins = aspects._joins(mech, (), tree, inside, comp)
    assert len(joins) and len(np.unique(connected_components(len(inside), np.concatenate([pairs, joins])))) == 1
    a, b = tree.index[inside[joins[:, 0]]], tree.index[inside[joins[:, 1]]]
    assert ({1, 14} == {*a[:, 2], *b[:, 2]}) and (np.abs(a[:, :2] - b[:, :2]) <= 1).all()  # nearest cells
    lo, hi = tree.bounds(inside[joins[0]])
    centres = 0.5 * (lo + hi)
    assert not certify_segments(mech, (), 1, centres[:1], centres[1:])[0]  # the long way round fails
    across = centres[1:] - [0.0, 0.0, 2 * PI * np.sign(centres[1, 2])]
    assert certify_segments(mech, (), 1, centres[:1], across)[0]  # the short way is inside


class BandWithHole:
    """The plane: inside(+) over the band 0.1 <= y <= 0.5 except a disc of radius 0.01 (a hole);
    a box is ALL when it lies in the band and misses the disc, NONE when it misses the band."""

    n_legs = 1
    dim = 2
    periodic = (False, False)
    hole = np.array([7.5, 5.0]) / 16

    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode=()) -> CellEnclosure:
        lo, hi = np.asarray(lo), np.asarray(hi)
        gap = np.hypot(*np.maximum(np.maximum(lo - self.hole, self.hole - hi), 0.0).T)  # box to the hole's centre
        in_band = (lo[:, 1] >= 0.1) & (hi[:, 1] <= 0.5)
        off_band = (hi[:, 1] < 0.1) | (lo[:, 1] > 0.5)
        limits = np.where(in_band & (gap > 0.01), ALL, np.where(off_band, NONE, PARTIAL)).astype(np.int8)
        k = len(lo)
        return CellEnclosure(np.full((k, 1), ALL, dtype=np.int8), limits[:, None], np.ones(k, dtype=np.int8))


def test_a_join_goes_round_a_hole_on_the_closest_segment():
    """16 x 16 cells: one inside cell (7, 3), a row of them at y = 6, the band's other cells
    boundary (pessimistic), the rest outside. The closest pair of centres, (7, 3) -> (7, 6), runs
    through the hole: the next closest, (7, 3) -> (6, 6) or (8, 6), passes it at 0.03 and joins."""
    mech = BandWithHole()

    def labels(i: np.ndarray) -> np.ndarray:
        x, y = i[:, 0], i[:, 1]
        lab = np.where((y >= 1) & (y <= 8), BOUNDARY, OUTSIDE).astype(np.int8)
        lab[(y == 6) | ((y == 3) & (x == 7))] = INSIDE_POS
        return lab

    index = np.asarray(list(itertools.product(range(16), repeat=2)))
    tree = CellTree(np.zeros(2), np.ones(2), 4, np.full(256, 4), index, labels(index), 0, (False, False))
    inside, comp, _ = _components(tree)
    assert len(np.unique(comp)) == 2
    lo, hi = tree.bounds(inside)
    centre = 0.5 * (lo + hi)
    a, b = (
        np.flatnonzero((tree.index[inside] == (7, 3)).all(axis=1)),
        np.flatnonzero((tree.index[inside] == (7, 6)).all(axis=1)),
    )
    assert not certify_segments(mech, (), 1, centre[a], centre[b])[0]  # the closest segment: through the hole
    joins = aspects._joins(mech, (), tree, inside, comp)
    assert len(joins) and (comp[joins[:, 0]] != comp[joins[:, 1]]).all()
    assert certify_segments(mech, (), 1, centre[joins[:, 0]], centre[joins[:, 1]]).all()


def test_refined_joins_wrap_across_the_seam():
    """The plane with a periodic axis (x, phi): the small component (one cell of layer 1) reaches
    layer 14 only through layer 15's and layer 0's boundary cells refined, across phi = +-pi."""
    mech = SeamSheet(2)
    tree = _uniform_tree(2, 4, lambda i: _seam_labels(i, i[:, 0] == 7))
    inside, comp, _ = _components(tree)
    assert len(np.unique(comp)) == 2
    joins = aspects._refined_joins(mech, (), tree, inside, comp)
    assert len(joins) and (comp[joins[:, 0]] != comp[joins[:, 1]]).all()
    assert set(tree.index[inside[joins.ravel()], 1].tolist()) == {1, 14}


class NeckAcrossTheSeam:
    """Inside(+) over two layers of phi (1 and 6 of 8: [-3 pi / 4, -pi / 2] and [pi / 2, 3 pi / 4]),
    joined only by a square tube of half-width 0.02 about (x, y) = (0.5625, 0.5625) (the centre of
    the depth-3 cells (4, 4, .)) through layers 7 and 0, across phi = +-pi: a neck thinner than a
    cell. Boxes and points are taken modulo 2 pi in phi (as the mechanisms' angles)."""

    n_legs = 1
    dim = 3
    periodic = (False, False, True)
    det_tolerance = 0.0
    layer = PI / 4
    centre = 0.5625
    half = 0.02

    def _phi(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The phi interval's layers: a box reaching into [k, k + 1] layers from -pi (mod 8)."""
        eps = 1e-9
        first = np.floor((lo - (-PI)) / self.layer + eps)
        last = np.ceil((hi - (-PI)) / self.layer - eps) - 1
        return first, last

    def _status(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        first, last = self._phi(lo[:, 2], hi[:, 2])
        one = first == last  # within one layer
        k = np.mod(first, 8)
        slab = one & np.isin(k, (1, 6))
        tube_layers = one & np.isin(k, (7, 0))
        in_tube = np.all((lo[:, :2] >= self.centre - self.half) & (hi[:, :2] <= self.centre + self.half), axis=1)
        off_tube = np.any((hi[:, :2] < self.centre - self.half) | (lo[:, :2] > self.centre + self.half), axis=1)
        off_all = one & ~np.isin(k, (1, 6, 7, 0))
        status = np.where(slab | (tube_layers & in_tube), ALL, PARTIAL)
        return np.where(off_all | (tube_layers & off_tube), NONE, status).astype(np.int8)

    def enclose(self, lo: np.ndarray, hi: np.ndarray, mode=()) -> CellEnclosure:
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        k = len(lo)
        return CellEnclosure(
            np.full((k, 1), ALL, dtype=np.int8), self._status(lo, hi)[:, None], np.ones(k, dtype=np.int8)
        )

    def inverse_kinematics(self, points: np.ndarray, mode=(), tol: float = 0.0):
        from region_engine.mechanisms.mechanism import IKResult

        p = np.asarray(points, dtype=float)
        ok = self._status(p, p) == ALL
        return IKResult(np.zeros((len(p), 1)), np.ones((len(p), 1), dtype=bool), ok[:, None])

    def det_a(self, points: np.ndarray, joints: np.ndarray) -> np.ndarray:
        return np.ones(len(np.asarray(points)))


def test_a_neck_across_the_seam_is_joined():
    """The cells see two components (the tube's cells are boundary); no segment between cell
    centres stays in the tube (its centres are off the tube, but (4, 4, .)); the neck joins link them
    through refined children that touch across phi = +-pi."""
    mech = NeckAcrossTheSeam()
    tree = build_tree(lambda a, b: label_cells(mech.enclose(a, b)), np.array([0.0, 0.0, -PI]),
                      np.array([1.0, 1.0, PI]), 3, mech.periodic)  # fmt: skip
    inside, comp, _ = _components(tree)
    assert len(np.unique(comp)) == 2
    assert len(aspects._joins(mech, (), tree, inside, comp)) == 0
    joins = aspects.neck_joins(mech, (), tree, inside, comp)
    assert len(joins) and (comp[joins[:, 0]] != comp[joins[:, 1]]).all()
    assert len(aspects.sheet_components(mech, (), tree)) == 1


def test_neighbourhood_wraps_the_periodic_axis():
    """Against brute force: every leaf holding a deepest cell within `reach` cells of the given
    cells, the distance along phi taken around the circle."""
    lo, hi = np.array([0.0, 0.0, -PI]), np.array([1.0, 1.0, PI])

    def classify(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # a mixed-level tree
        return np.where((a[:, 0] < 0.3) | (b[:, 2] > 2.0), BOUNDARY, INSIDE_POS).astype(np.int8)

    tree = build_tree(classify, lo, hi, 4, (False, False, True))
    n = 2**tree.depth
    cells = np.array([[0, 5, 0], [9, 15, 15], [3, 3, 1], [15, 0, 14]])
    span = 2 ** (tree.depth - tree.level.astype(np.int64))
    first = tree.index.astype(np.int64) * span[:, None]  # deepest cells first[i] .. first[i] + span - 1
    for reach, with_self in ((1, True), (2, False)):
        got = _neighbourhood(tree, cells, reach, with_self)
        want = set()
        for row, c in enumerate(cells):
            for off in itertools.product(range(-reach, reach + 1), repeat=3):
                if not with_self and not any(off):
                    continue
                q = c + np.array(off)
                q[2] %= n
                if ((q < 0) | (q >= n)).any():
                    continue
                holds = np.all((first <= q) & (q < first + span[:, None]), axis=1)
                want |= {(row, int(leaf)) for leaf in np.flatnonzero(holds)}
        assert {(int(r), int(f)) for r, f in got} == want
        assert any(cells[r, 2] == 0 and first[f, 2] + span[f] == n for r, f in got)  # a wrapped one


@pytest.mark.parametrize("kind", ["innocenti", "rrr-symmetric"])
def test_enclosures_take_phi_modulo_a_turn(kind):
    """The segments across the seam leave the pose box in phi: the mechanisms' labels of a box and
    of its copies a turn away agree (planar3.py: phi enters only as an angle)."""
    mech = design_from_dict(ref.DESIGNS3[kind])
    lo, hi = mech.workspace_box()
    rng = np.random.default_rng(7)
    a = lo + rng.random((3000, 3)) * (hi - lo)
    size = rng.random((3000, 1)) * (hi - lo) / 16
    for mode in mech.modes[:2]:
        base = label_cells(mech.enclose(a, a + size, mode))
        assert len(np.unique(base)) > 2
        for turns in (-1, 1, 2):
            shift = np.array([0.0, 0.0, 2 * PI * turns])
            assert np.array_equal(label_cells(mech.enclose(a + shift, a + size + shift, mode)), base)
