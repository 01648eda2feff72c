"""The small-query fast paths give the general code's answers exactly."""

from __future__ import annotations

import importlib

import numpy as np
import orjson
from conftest import SPLIT_DESIGN
from locate_reference import block_read_mismatches

from region_engine import build_model, design_from_dict, locate, paper_design
from region_engine.errors import QueryError
from region_engine.paving.labels import label_sign
from region_engine.tasks import lookup
from region_engine.tasks.warm import warm, warmed

warm_module = importlib.import_module("region_engine.tasks.warm")

p2p = importlib.import_module("region_engine.tasks.point_to_point")  # the package re-exports the function


def test_small_dynamic_programming_equals_the_vectorised_one(monkeypatch):
    rng = np.random.default_rng(0)
    for trial in range(400):
        k, w, p, n_r = (int(rng.integers(lo, hi)) for lo, hi in ((2, 9), (1, 5), (1, 15), (1, 3)))
        dist = rng.integers(0, 4, size=(k, k)).astype(float)
        dist = np.minimum(dist, dist.T)
        np.fill_diagonal(dist, 0)
        dist[rng.random((k, k)) < 0.2] = np.inf
        asp = rng.integers(-1, k, size=(n_r, p, w))
        if trial % 3 == 0:
            asp[rng.random(asp.shape) < 0.5] = -1
        small = p2p._layered_shortest_path_small(dist, asp)
        monkeypatch.setattr(p2p, "SMALL_DP", -1)
        general = p2p._layered_shortest_path(dist, asp)
        monkeypatch.undo()
        assert np.array_equal(small[0], general[0]) and np.array_equal(small[1], general[1])


def test_all_modes_at_once_equals_inverse_kinematics_per_mode():
    rng = np.random.default_rng(1)
    for mech in (paper_design(), design_from_dict(SPLIT_DESIGN)):
        lo, hi = mech.workspace_box()
        pts = rng.uniform(lo - 2, hi + 2, size=(500, 2))
        pts[0] = mech.bases[0]  # r = 0 at a base
        iks, det = mech.all_modes(pts)
        for ik, mode, d in zip(iks, mech.modes, det, strict=True):
            ref = mech.inverse_kinematics(pts, mode)
            assert np.array_equal(ik.reach, ref.reach) and np.array_equal(ik.in_limits, ref.in_limits)
            assert np.allclose(ik.joints, ref.joints, equal_nan=True, atol=1e-12)
            ok = ik.valid
            assert np.allclose(d[ok], mech.det_a(pts[ok], ik.joints[ok]), rtol=1e-9, atol=1e-9)


def test_locate_in_one_numbering_equals_each_sheets_tree(split_model):
    rng = np.random.default_rng(2)
    pts = rng.uniform(*split_model.box, size=(2000, 2))
    loc = locate(split_model, pts)
    for s, tree in enumerate(split_model.trees):
        leaf = tree.locate(pts)
        lab = label_sign(tree.label[np.maximum(leaf, 0)])
        asp = np.where(leaf >= 0, split_model.aspect_of[s][np.maximum(leaf, 0)], -1)
        cert = loc.valid[:, s] & (asp >= 0) & (lab == loc.det_sign[:, s])
        assert np.array_equal(loc.certified[:, s], cert)
        assert np.array_equal(loc.aspect[cert, s], asp[cert])


# ----------------------------------------------------------- few points (tasks/lookup.py)
FULL_TURN_DESIGN = {**SPLIT_DESIGN, "joint_limits": [[-np.pi, np.pi], [0.0, 2 * np.pi]]}


def _random_points(rng: np.random.Generator, box: tuple[np.ndarray, np.ndarray], k: int) -> np.ndarray:
    """Inside and around the box, some on the corners of cells (where rounding would show)."""
    lo, hi = box
    pts = lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * rng.random((k, len(lo)))
    grid = 2 ** int(rng.integers(1, 12))
    on_grid = lo + (hi - lo) * rng.integers(0, grid + 1, (k, len(lo))) / grid
    return np.where(rng.random((k, 1)) < 0.3, on_grid, pts)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


def test_compiled_all_modes_is_all_modes_bit_for_bit():
    """Batches of 1 to 300 points (numpy's SIMD loops treat short arrays and tails apart)."""
    rng = np.random.default_rng(4)
    for mech in (paper_design(), design_from_dict(SPLIT_DESIGN), design_from_dict(FULL_TURN_DESIGN)):
        lo, hi = mech.workspace_box()
        for k in (1, 2, 3, 7, 10, 16, 300):
            pts = rng.uniform(lo - 2, hi + 2, size=(k, 2))
            pts[0] = mech.bases[k % 2]  # r = 0 at a base
            valid, joints, det = mech.all_modes_small(pts)
            iks, ref_det = mech.all_modes(pts)
            assert _same(valid, np.stack([ik.valid for ik in iks], axis=1))
            assert _same(joints, np.stack([ik.joints for ik in iks], axis=1))
            assert _same(det, np.asarray(ref_det).T)


def test_few_point_location_is_locate(paper_model, split_model):
    """Raster cells with finer leaves read through the blocks (split_model at depth 10 has them)."""
    rng = np.random.default_rng(5)
    full_turn = build_model(design_from_dict(FULL_TURN_DESIGN), depth=8)
    for model in (paper_model, split_model, full_turn):
        assert lookup.table(model) is not None
        for _ in range(60):
            pts = _random_points(rng, model.box, int(rng.integers(1, 20)))
            few, ref = lookup.locate_few(model, pts), locate(model, pts)
            for name in ("valid", "joints", "det_sign", "aspect", "certified"):
                assert _same(getattr(few, name), getattr(ref, name)), name
    assert lookup.table(split_model).blocks.shape[1:] == (2, 2)  # depth 10 over a 2^9 raster


def _answer(fn, *args) -> bytes | tuple[str, str]:
    try:
        return orjson.dumps(fn(*args))
    except QueryError as exc:
        return exc.field, str(exc)


def test_few_point_task_answers_as_the_vectorised_one(split_model, monkeypatch):
    """Byte for byte: feasible tasks with branch changes, infeasible ones, start configurations
    (valid and not), points outside the workspace."""
    monkeypatch.setattr(p2p, "warmed", lambda model: False)  # the reference: numpy's DP, not the kernel
    rng = np.random.default_rng(6)
    model, tab = split_model, lookup.table(split_model)
    cand = _random_points(rng, model.box, 400)
    loc = locate(model, cand)
    reg = np.where(loc.aspect >= 0, model.region_of[np.maximum(loc.aspect, 0)], -1)
    kinds = {"feasible": 0, "infeasible": 0, "changes": 0, "error": 0}
    for trial in range(150):
        k = int(rng.integers(1, p2p.SMALL_TASK + 1))
        if trial % 2:  # points holding a configuration in one R_j
            pool = cand[(reg == trial % len(model.regions)).any(axis=1)]
            pts = pool[rng.integers(0, len(pool), k)]
        else:
            pts = _random_points(rng, model.box, k)
        start = None
        if trial % 3 == 0:
            first = locate(model, pts[:1])
            modes = np.flatnonzero(first.valid[0])
            if len(modes):
                start = first.joints[0, int(rng.choice(modes))] + (1e-3 if trial % 9 == 0 else 0.0)
        few = _answer(p2p._point_to_point_few, model, tab, pts, start)
        assert few == _answer(p2p._point_to_point, model, pts, start)
        kind = (
            "error" if isinstance(few, tuple) else "feasible" if few.startswith(b'{"feasible":true') else "infeasible"
        )
        kinds[kind] += 1
        kinds["changes"] += kind == "feasible" and b'"total_branch_changes":0,' not in few
    assert all(n >= 5 for n in kinds.values()), kinds


def test_few_point_location_is_locate_on_3dof_designs_and_across_the_seam():
    """3-DOF designs (the 3-RPR's periodic phi, the 3-RRR's eight modes): poses within 1e-7 of
    phi = +-pi, beyond a full turn, and near boundaries, where locate's local
    check decides (the few path must make the same call)."""
    import reference3 as ref3

    rng = np.random.default_rng(11)
    for design, depth in ((ref3.INNOCENTI_3RPR, 5), (ref3.RRR_LIMITED, 4)):
        model = build_model(design_from_dict(design), depth=depth)
        assert lookup.table(model) is not None
        checked = 0
        for _ in range(40):
            pts = _random_points(rng, model.box, int(rng.integers(1, 16)))
            if model.mechanism.periodic[2]:
                pts[::2, 2] = np.pi + rng.choice([-1, 1], len(pts[::2])) * rng.uniform(0, 1e-7, len(pts[::2]))
                pts[1::3, 2] += 2 * np.pi * rng.integers(-2, 3, len(pts[1::3]))
            few, want = lookup.locate_few(model, pts), locate(model, pts)
            for name in ("valid", "joints", "det_sign", "aspect", "certified"):
                assert _same(getattr(few, name), getattr(want, name)), (design["kind"], name)
            checked += int((want.valid & ~want.certified).sum())
        assert checked > 0  # the local check was exercised


def test_small_tasks_take_the_compiled_path_once_the_model_is_warm(monkeypatch):
    """Before `warm` a small task takes the vectorised path, after it the compiled one; the
    background warm-up and a blocking call to it do the work once."""
    model = build_model(paper_design(), depth=7)
    pts = [[3.5, 8.0], [2.0, 9.0], [4.0, 7.5]]
    cold = orjson.dumps(p2p.point_to_point(model, pts))
    calls = []
    few = p2p._point_to_point_few
    monkeypatch.setattr(p2p, "_point_to_point_few", lambda *a: calls.append(1) or few(*a))
    p2p.point_to_point(model, pts)
    assert calls == [] and not warmed(model)  # not warm: vectorised
    runs = []
    inner = warm_module._warm
    monkeypatch.setattr(warm_module, "_warm", lambda *a: runs.append(1) or inner(*a))
    warm(model, background=True)
    warm(model)  # waits for the background warm-up, does not repeat it
    warm(model, background=True)
    assert warmed(model) and runs == [1]
    assert calls == []
    assert orjson.dumps(p2p.point_to_point(model, pts)) == cold
    assert len(calls) == 1


def test_kernels_compile_without_a_writable_cache(monkeypatch):
    """numba refuses cache=True where no cache directory is writable (a read-only install):
    the kernel is then compiled per process, and it still runs."""
    import region_engine.compiled as compiled

    real = compiled.njit

    def njit(**options):
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'f.py'")
        return real(**options)

    monkeypatch.setattr(compiled, "njit", njit)

    def f(x):
        return x + 1

    assert compiled.kernel(f)(41) == 42


def test_importing_the_engine_or_the_app_does_not_load_numba():
    """numba and LLVM (about 0.3 s, 65 MB) load with the first kernel, not with the package:
    build processes, the CLI and study workers that never answer a small task skip them."""
    import subprocess
    import sys

    code = "import sys, region_engine, region_engine.tasks, app.main; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr


def test_block_reads_are_each_sheets_tree_at_every_block_depth(split_model, monkeypatch):
    """locate's raster + dense blocks + deeper search against CellTree.containing, with the blocks
    stopping at every level from the raster's (split_model: depth 10, raster level 9)."""
    assert block_read_mismatches(split_model, monkeypatch) == {9: 0, 10: 0}


def test_block_reads_with_a_level_that_holds_no_leaf(monkeypatch):
    """A level below the blocks with no leaf in any sheet (a build stops once no cell is undecided):
    the search finds nothing there and goes on, as CellTree.containing."""
    import itertools
    import types

    from region_engine.paving.tree import CellTree

    idx9 = np.array([c for c in itertools.product(range(512), repeat=2) if c != (0, 0)])
    idx10 = np.array(list(itertools.product(range(2), repeat=2)))
    tree = CellTree(box_lo=np.zeros(2), box_hi=np.ones(2), depth=11,
                    level=np.r_[np.full(len(idx9), 9), np.full(4, 10)], index=np.r_[idx9, idx10],
                    label=np.full(len(idx9) + 4, 1, dtype=np.int8))  # fmt: skip
    model = types.SimpleNamespace(
        trees=[tree], aspect_of=[np.zeros(len(tree.level), dtype=np.int64)], part_of=[np.zeros((0, 2), np.int64)]
    )
    assert block_read_mismatches(model, monkeypatch, cells=20_000) == {9: 0, 10: 0, 11: 0}
