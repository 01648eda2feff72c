from __future__ import annotations

import json
import multiprocessing as mp

import numpy as np
import pytest

from region_engine import CacheError, design_from_dict, load, load_or_build, locate, save
from region_engine.persistence import model_dir, paths


@pytest.mark.slow
def test_round_trip_keeps_point_location_and_geometry(paper_model, tmp_path):
    save(paper_model, tmp_path)
    loaded = load(tmp_path, paper_model.mechanism, paper_model.depth)
    assert loaded is not None
    pts = np.random.default_rng(3).uniform(*paper_model.box, size=(3000, 2))
    a, b = locate(paper_model, pts), locate(loaded, pts)
    assert np.array_equal(a.aspect, b.aspect) and np.array_equal(a.certified, b.certified)
    assert [x.id for x in loaded.aspects] == [x.id for x in paper_model.aspects]
    assert loaded.transitions == paper_model.transitions
    assert np.allclose(loaded.distance, paper_model.distance)
    for s1, s2 in zip(loaded.geometry.aspects, paper_model.geometry.aspects, strict=True):
        assert s1.areas == s2.areas


def test_loaded_arrays_are_read_only_maps_of_the_files(split_model, tmp_path):
    save(split_model, tmp_path)
    loaded = load(tmp_path, split_model.mechanism, split_model.depth)
    for arr in (loaded.trees[0].label, loaded.trees[0].index, loaded.aspect_of[0]):
        assert not arr.flags.writeable
        assert isinstance(arr.base, np.memmap) or isinstance(getattr(arr.base, "base", None), np.memmap)


def test_cache_key_depends_on_design_and_depth(paper_model, split_model, tmp_path):
    assert paths(tmp_path, paper_model.mechanism, 11) != paths(tmp_path, paper_model.mechanism, 10)
    assert paths(tmp_path, paper_model.mechanism, 10) != paths(tmp_path, split_model.mechanism, 10)
    assert load(tmp_path, paper_model.mechanism, 11) is None


@pytest.mark.parametrize("damage", ["truncate", "flip", "meta", "missing"])
def test_corrupt_cache_is_detected_and_rebuilt(split_model, tmp_path, damage):
    folder, meta = paths(tmp_path, split_model.mechanism, split_model.depth)
    save(split_model, tmp_path)
    arr = folder / "s0_label.npy"
    if damage == "truncate":
        arr.write_bytes(arr.read_bytes()[:1000])
    elif damage == "flip":
        data = bytearray(arr.read_bytes())
        data[len(data) // 2] ^= 0xFF
        arr.write_bytes(bytes(data))
    elif damage == "meta":
        meta.write_text("{not json")
    else:
        arr.unlink()
    with pytest.raises(CacheError):
        load(tmp_path, split_model.mechanism, split_model.depth)
    model, source, warnings = load_or_build(split_model.mechanism, split_model.depth, tmp_path)
    assert source == "built" and warnings
    assert len(model.aspects) == len(split_model.aspects)
    assert load(tmp_path, split_model.mechanism, split_model.depth) is not None  # rewritten
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_a_killed_builds_leftovers_are_removed_by_the_next_build(split_model, tmp_path):
    folder = model_dir(tmp_path, split_model.mechanism, split_model.depth)
    leftover = tmp_path / f".{folder.name}.abc123.tmp"
    leftover.mkdir()
    (leftover / "s0_level.npy").write_bytes(b"half")
    load_or_build(split_model.mechanism, split_model.depth, tmp_path)
    assert not leftover.exists() and load(tmp_path, split_model.mechanism, split_model.depth) is not None


def test_unwritable_cache_degrades_to_memory(split_model, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    _model, source, warnings = load_or_build(split_model.mechanism, split_model.depth, blocker / "cache")
    assert source == "built" and any("in memory" in w for w in warnings)


SMALL = {"kind": "five-bar", "bases": [[0, 0], [6, 0]], "proximal": [7, 7], "distal": [4, 4],
         "joint_limits": [[0, 3.14159], [0, 3.14159]]}  # fmt: skip


def _build_in_child(cache: str, depth: int, queue) -> None:
    from region_engine import design_from_dict, load_or_build

    _model, source, _ = load_or_build(design_from_dict(SMALL), depth, cache)
    queue.put(source)


def test_two_processes_on_an_empty_cache_build_once(tmp_path):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_build_in_child, args=(str(tmp_path), 8, queue)) for _ in range(2)]
    for p in procs:
        p.start()
    sources = sorted(queue.get(timeout=120) for _ in procs)
    for p in procs:
        p.join(timeout=30)
    assert sources == ["built", "cache"]  # the second waited for the lock and loaded the first's model
    folder = model_dir(tmp_path, design_from_dict(SMALL), 8)
    assert json.loads((folder / "meta.json").read_text())["depth"] == 8


@pytest.mark.parametrize("which", ["planar", "3-RRR"])
def test_saved_aspect_parts_equal_the_recomputed_ones(paper_model, tmp_path, which):
    """A loaded model takes its aspect parts (outer cells, estimate sub-cells) from the files: the
    same arrays as computing them again; a cache saved without them still loads and computes them."""
    import reference3 as ref

    from region_engine import build_model
    from region_engine.regions import volumes
    from region_engine.regions.geometry3 import slice_geometry

    model = paper_model if which == "planar" else build_model(design_from_dict(ref.RRR_SYMMETRIC), 4)
    save(model, tmp_path)
    loaded = load(tmp_path, model.mechanism, model.depth)
    seeded = volumes._PARTS.get(loaded)
    assert seeded is not None  # from the files, before anything asked for them
    fresh = volumes._aspect_parts(loaded)
    assert len(fresh) == len(seeded) == len(model.aspects) > 0
    for a, b in zip(seeded, fresh, strict=True):
        assert a.sheet == b.sheet
        for name in ("inner", "outer", "sub"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
    if which == "3-RRR":
        shown = slice_geometry(loaded, 0.3).aspects
        assert [s.areas for s in shown] == [s.areas for s in slice_geometry(model, 0.3, fresh).aspects]
    # an older cache: no parts files (their names and checksums gone from the metadata)
    folder, meta_path = paths(tmp_path, model.mechanism, model.depth)
    meta = json.loads(meta_path.read_text())
    for name in [n for n in meta["files"] if n.startswith("parts_")]:
        (folder / name).unlink()
        del meta["files"][name]
    meta_path.write_text(json.dumps(meta))
    old = load(tmp_path, model.mechanism, model.depth)
    assert old not in volumes._PARTS
    again = volumes.aspect_parts(old)
    assert all(np.array_equal(a.outer, b.outer) for a, b in zip(again, fresh, strict=True))


def test_aspect_parts_out_of_range_are_a_cache_error(split_model, tmp_path):
    """Parts files that pass their checksum but point outside the model (written by a broken
    build) are refused like any untrustworthy cache, never served as an IndexError later."""
    from region_engine.persistence import _sha256

    save(split_model, tmp_path)
    folder, meta_path = paths(tmp_path, split_model.mechanism, split_model.depth)
    meta = json.loads(meta_path.read_text())
    outer = np.load(folder / "parts_outer.npy")
    assert len(outer) > 0
    np.save(folder / "parts_outer.npy", outer + 10**9)
    meta["files"]["parts_outer.npy"] = _sha256(folder / "parts_outer.npy")
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(CacheError, match="out of range"):
        load(tmp_path, split_model.mechanism, split_model.depth)


def test_neck_boxes_round_trip_and_a_bad_one_is_a_cache_error(tmp_path):
    """A 3-D model's neck proofs' inside children and their links (RegionModel.neck_boxes, what a
    plan routes through) are saved and loaded as they were built, read-only; a child outside the
    box or a link out of range (files that pass their checksums) are refused like any
    untrustworthy cache; a cache of the format before them is another format: rebuilt, not read."""
    from dataclasses import replace

    import reference3 as ref

    from region_engine import build_model
    from region_engine.persistence import FORMAT, NECK_ARRAYS, _sha256
    from region_engine.regions.kept_necks import keep_necks

    model = build_model(design_from_dict(ref.RRR_SYMMETRIC), 4)
    assert len(model.neck_boxes) == len(model.trees)
    rng = np.random.default_rng(0)
    level = rng.integers(5, 8, 60)  # boxes below the deepest cells (depth 4), some touching leaves
    index = (rng.random((60, 3)) * (1 << level)[:, None]).astype(np.int64)
    made = keep_necks(model.trees[0], [(level, index)])
    assert len(made.to) and (made.to < 0).any()
    model = replace(model, neck_boxes=(made, *model.neck_boxes[1:]))
    save(model, tmp_path)
    loaded = load(tmp_path, model.mechanism, model.depth)
    for got, want in zip(loaded.neck_boxes, model.neck_boxes, strict=True):
        for name in NECK_ARRAYS:
            a, b = getattr(got, name), getattr(want, name)
            assert np.array_equal(a, b) and a.dtype == b.dtype and not a.flags.writeable, name
    folder, meta_path = paths(tmp_path, model.mechanism, model.depth)
    meta = json.loads(meta_path.read_text())
    for name, value, words in (("index", 1 << int(made.level[0]), "neck children out of range"),
                               ("to", len(made.level), "neck links out of range")):  # fmt: skip
        good = np.load(folder / f"s0_neck_{name}.npy")
        bad = good.copy()
        bad.flat[1] = value
        for arr in (bad, good):
            np.save(folder / f"s0_neck_{name}.npy", arr)
            meta["files"][f"s0_neck_{name}.npy"] = _sha256(folder / f"s0_neck_{name}.npy")
            meta_path.write_text(json.dumps(meta))
            if arr is bad:
                with pytest.raises(CacheError, match=words):
                    load(tmp_path, model.mechanism, model.depth)
    assert load(tmp_path, model.mechanism, model.depth) is not None
    meta["format"] = FORMAT - 1
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(CacheError, match="another design, depth or format"):
        load(tmp_path, model.mechanism, model.depth)
