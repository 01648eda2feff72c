from __future__ import annotations

import numpy as np
import pytest

from region_engine import CacheError, load, load_or_build, locate, save
from region_engine.persistence import paths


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


def test_cache_key_depends_on_design_and_depth(paper_model, split_model, tmp_path):
    assert paths(tmp_path, paper_model.mechanism, 11) != paths(tmp_path, paper_model.mechanism, 10)
    assert paths(tmp_path, paper_model.mechanism, 10) != paths(tmp_path, split_model.mechanism, 10)
    assert load(tmp_path, paper_model.mechanism, 11) is None


@pytest.mark.parametrize("damage", ["truncate", "flip", "meta"])
def test_corrupt_cache_is_detected_and_rebuilt(split_model, tmp_path, damage):
    npz, meta = paths(tmp_path, split_model.mechanism, split_model.depth)
    save(split_model, tmp_path)
    if damage == "truncate":
        npz.write_bytes(npz.read_bytes()[:1000])
    elif damage == "flip":
        data = bytearray(npz.read_bytes())
        data[len(data) // 2] ^= 0xFF
        npz.write_bytes(bytes(data))
    else:
        meta.write_text("{not json")
    with pytest.raises(CacheError):
        load(tmp_path, split_model.mechanism, split_model.depth)
    model, source, warnings = load_or_build(split_model.mechanism, split_model.depth, tmp_path)
    assert source == "built" and warnings
    assert len(model.aspects) == len(split_model.aspects)
    assert load(tmp_path, split_model.mechanism, split_model.depth) is not None  # rewritten


def test_unwritable_cache_degrades_to_memory(split_model, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    _model, source, warnings = load_or_build(split_model.mechanism, split_model.depth, blocker / "cache")
    assert source == "built" and any("in memory" in w for w in warnings)
