"""regions.png: a 3-DOF design gets slices at a few orientations beside its xy projection; the
five-bar's picture keeps its layout."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import matplotlib.colors as mcolors
import matplotlib.image as mpimg
import numpy as np
import pytest

from app.formats.render import COLOURS, COLUMNS, PANEL_PX, panels, render_png, size
from region_engine import build_model, load_design
from region_engine.regions.geometry3 import slice_geometry
from region_engine.regions.pictures import slice_orientations

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
BACKGROUND = "#edf2f7"  # the workspace's outer bound under each panel's shapes


@pytest.fixture(scope="module")
def rpr_model():
    return build_model(load_design(EXAMPLES / "innocenti-3rpr.json"), 5)


def test_slices_spread_over_the_orientation_range(rpr_model):
    # periodic phi: a full turn from -pi; a limited phi: the centres of four equal parts
    assert np.allclose(slice_orientations(rpr_model), [-math.pi, -math.pi / 2, 0, math.pi / 2])
    design = json.loads((EXAMPLES / "3rrr.json").read_text())
    lo, hi = design["orientation_limits"]
    limited = build_model(load_design(EXAMPLES / "3rrr.json"), 4)
    assert np.allclose(slice_orientations(limited), [lo + (k + 0.5) * (hi - lo) / 4 for k in range(4)])


def _shown(png: np.ndarray, k: int, sign: int) -> int:
    """Pixels of grid cell k painted in the colour of det A sign `sign` (alpha 0.8 on the background)."""
    row, col = divmod(k, COLUMNS)
    block = png[row * PANEL_PX : (row + 1) * PANEL_PX, col * PANEL_PX : (col + 1) * PANEL_PX, :3]
    want = 0.8 * np.array(mcolors.to_rgb(COLOURS[sign])) + 0.2 * np.array(mcolors.to_rgb(BACKGROUND))
    return int((np.abs(block - want).max(axis=2) < 0.02).sum())


def test_3dof_picture_has_the_projection_then_a_row_of_slices(rpr_model):
    grid = panels(rpr_model)
    first = 1 + len(rpr_model.regions) + len(rpr_model.aspects)
    assert all(p is not None and p.title.endswith("(xy projection)") for p in grid[:first])
    aspects = [p.title.split("\n")[0] for p in grid[1 + len(rpr_model.regions) : first]]
    assert all(t.startswith(f"{a.id}  det A ") for t, a in zip(aspects, rpr_model.aspects, strict=True)), aspects
    start = math.ceil(first / COLUMNS) * COLUMNS  # the slices begin a new row
    assert all(p is None for p in grid[first:start]) and len(grid) == start + 4
    phis = slice_orientations(rpr_model)
    assert [p.title.split(":")[0] for p in grid[start:]] == [f"slice phi = {phi:.3f} rad" for phi in phis]
    png = mpimg.imread(io.BytesIO(render_png(rpr_model)))
    width, height = size(rpr_model)
    assert png.shape[:2] == (height, width) == (math.ceil(len(grid) / COLUMNS) * PANEL_PX, COLUMNS * PANEL_PX)
    # each slice panel paints each sign where (and about as much as) that sign's N-regions are at
    # that phi: pixels per unit area agree across panels (same axes), so a panel drawing another
    # orientation's slice, or none, is caught
    ratios = []
    for k, phi in zip(range(start, len(grid)), phis, strict=True):
        cut = slice_geometry(rpr_model, phi)
        for sign in (1, -1):
            area = sum(s.estimate.area for r, s in zip(rpr_model.regions, cut.regions, strict=True) if r.sign == sign)
            pixels = _shown(png, k, sign)
            assert (pixels > 0) == (area > 0), (phi, sign, pixels, area)
            if area > 0.05 * cut.workspace.estimate.area and area > 50:
                ratios.append(pixels / area)
    assert len(ratios) >= 3 and max(ratios) < 1.2 * min(ratios), ratios


def test_five_bar_picture_keeps_its_layout(paper_model):
    grid = panels(paper_model)
    ids = ["W"] + [r.id for r in paper_model.regions] + [a.id for a in paper_model.aspects]
    assert [p.title.split()[0] for p in grid] == ids  # no slices, no empty cells
    assert all("projection" not in p.title and "slice" not in p.title for p in grid)
    assert slice_orientations(paper_model) == ()
    assert size(paper_model) == (COLUMNS * PANEL_PX, math.ceil(len(ids) / COLUMNS) * PANEL_PX)
