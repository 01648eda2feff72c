"""Static pictures of the regions (matplotlib, headless): the paper's figures as a grid.

Panel order: the workspace, each N-connected region, each T-connected region; each titled
with its id, det A sign, working mode and area; the design's obstacles drawn hatched on each.
Size: COLUMNS panels of PANEL_PX square per row.
"""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import PathPatch
from matplotlib.path import Path
from shapely.geometry.base import BaseGeometry

from region_engine import RegionModel, mode_name

COLUMNS = 4
PANEL_PX = 400
DPI = 100
COLOURS = {1: "#2b6cb0", -1: "#c53030", 0: "#4a5568"}


def size(model: RegionModel) -> tuple[int, int]:
    """(width, height) in pixels of the picture of this model."""
    panels = 1 + len(model.regions) + len(model.aspects)
    return COLUMNS * PANEL_PX, math.ceil(panels / COLUMNS) * PANEL_PX


def _patch(geom: BaseGeometry, **style) -> PathPatch:
    verts, codes = [], []
    for poly in getattr(geom, "geoms", [geom]):
        for ring in [poly.exterior, *poly.interiors]:
            xy = list(ring.coords)
            verts += xy
            codes += [Path.MOVETO] + [Path.LINETO] * (len(xy) - 2) + [Path.CLOSEPOLY]
    return PathPatch(Path(verts, codes), **style)


def render_png(model: RegionModel) -> bytes:
    geom = model.geometry
    panels = [("W  workspace", geom.workspace.estimate, 0, geom.workspace.areas["estimate"])]
    for r, shape in zip(model.regions, geom.regions, strict=True):
        sign = "+" if r.sign > 0 else "-"
        panels.append((f"{r.id}  N-region, det A {sign}", shape.estimate, r.sign, shape.areas["estimate"]))
    for a, shape in zip(model.aspects, geom.aspects, strict=True):
        sign = "+" if a.sign > 0 else "-"
        panels.append((f"{a.id}  mode {mode_name(a.mode)}, det A {sign} ({a.region})", shape.estimate, a.sign,
                       shape.areas["estimate"]))  # fmt: skip
    width, height = size(model)
    rows = height // PANEL_PX
    fig, axes = plt.subplots(rows, COLUMNS, figsize=(width / DPI, height / DPI), dpi=DPI, squeeze=False)
    lo, hi = model.box
    bases = model.mechanism.describe().get("bases", [])
    free = getattr(model.mechanism, "free_constraints", None)
    obstacles = free.obstacle_shapes() if free is not None else []
    for ax, panel in zip(axes.ravel(), panels + [None] * (rows * COLUMNS - len(panels)), strict=True):
        ax.set_axis_off()
        if panel is None:
            continue
        title, shape, sign, area = panel
        ax.add_patch(_patch(geom.workspace.outer, facecolor="#edf2f7", edgecolor="#a0aec0", linewidth=0.5))
        ax.add_patch(_patch(shape, facecolor=COLOURS[sign], edgecolor="black", linewidth=0.4, alpha=0.8))
        for o in obstacles:
            ax.add_patch(_patch(o, facecolor="#2d3748", edgecolor="black", linewidth=0.4, hatch="////", alpha=0.9))
        for b in bases:
            ax.plot(*b, marker="^", color="black", markersize=6)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{title}\narea {area:.3f}", fontsize=9)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.95, wspace=0.05, hspace=0.25)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()
