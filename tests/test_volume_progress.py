"""A build's progress moves during the volumes phase (two thirds of a 3-D build): compute_volumes
reports increasing fractions within [0, 1], finish_model maps them into the build's overall
fraction, and the volumes are those computed without a callback."""

from __future__ import annotations

import numpy as np
import pytest
import reference3 as ref

from region_engine import build_model, design_from_dict, paper_design
from region_engine.regions.build import PHASES, BuildProgress, finish_model
from region_engine.regions.volumes import compute_volumes

DESIGNS = {
    "3-RPR": (lambda: design_from_dict(ref.INNOCENTI_3RPR), 5),  # one sheet: steps within it
    "five-bar": (paper_design, 6),  # four sheets
}


@pytest.mark.parametrize("name", DESIGNS)
def test_the_volumes_report_increasing_fractions_and_do_not_change(name):
    make, depth = DESIGNS[name]
    seen: list[float] = []
    reported = compute_volumes(build_model(make(), depth=depth), seen.append)
    plain = compute_volumes(build_model(make(), depth=depth))  # another model: nothing shared, no callback
    assert reported == plain
    assert len(set(seen)) >= 5, seen
    assert all(0.0 <= f <= 1.0 for f in seen) and np.all(np.diff(seen) > 0), seen
    assert seen[-1] == pytest.approx(1.0)


def _built_reporting(mech, depth: int, phase: str) -> tuple:
    """(model, its BuildProgress, the fractions reported in `phase`) of a build and finish_model,
    after checking every fraction reported is in [0, 1] and none goes back."""
    calls: list[tuple[float, str]] = []
    report = BuildProgress(lambda fraction, cells, phase: calls.append((fraction, phase)), mech.dim)
    model = build_model(mech, depth=depth, progress=report)
    finish_model(model, report)
    fractions = [f for f, _ in calls]
    assert all(0.0 <= f <= 1.0 for f in fractions) and np.all(np.diff(fractions) >= 0), calls
    return model, report, [f for f, p in calls if p == phase]


def test_a_build_reports_within_the_volumes_phase():
    """What /ready's progress and the CLI bar show: several steps between the start of the
    volumes phase and the start of the geometry phase, not one value for the whole phase."""
    mech = design_from_dict(ref.INNOCENTI_3RPR)
    model, report, volumes = _built_reporting(mech, 5, "volumes")
    start, end = report.start["volumes"], report.start["geometry"]
    assert len(set(volumes)) >= 5, volumes
    assert min(volumes) == pytest.approx(start) and max(volumes) == pytest.approx(end)
    assert end - start == pytest.approx(report.share["volumes"]) and PHASES.index("volumes") < PHASES.index("geometry")
    assert model.volumes == compute_volumes(build_model(mech, depth=5))


def test_a_planar_build_reports_within_the_geometry_phase():
    """The geometry is two thirds of a planar build: its phase moves too, and the shapes are those
    computed without a callback (the areas of every aspect and region)."""
    mech = paper_design()
    model, report, geometry = _built_reporting(mech, 7, "geometry")
    start = report.start["geometry"]
    assert len(set(geometry)) >= 5, geometry
    assert min(geometry) == pytest.approx(start) and max(geometry) == pytest.approx(start + report.share["geometry"])
    plain = build_model(mech, depth=7).geometry  # another model, no callback
    assert [s.areas for s in model.geometry.aspects] == [s.areas for s in plain.aspects]
    assert [s.areas for s in model.geometry.regions] == [s.areas for s in plain.regions]


@pytest.mark.parametrize("name", DESIGNS)
def test_one_sheet_unions_counted_on_leaves_equal_the_raster(name):
    """volumes.sheet_union (counts on the leaves) against raster_union (a dense raster of the
    deepest cells) for each aspect alone and for all the aspects of each sheet together."""
    from region_engine.regions.volumes import aspect_parts, raster_union, sheet_union

    make, depth = DESIGNS[name]
    model = build_model(make(), depth=depth)
    parts = aspect_parts(model)
    groups = [[a] for a in range(len(parts))]
    groups += [[a for a in range(len(parts)) if parts[a].sheet == s] for s in range(len(model.trees))]
    for members in groups:
        assert sheet_union(model, parts, members) == raster_union(model, parts, members), members
    assert any(len(m) > 1 for m in groups)
