"""Static pictures of the regions (matplotlib, headless): the paper's figures as a grid.

Panel order: the workspace, each N-connected region, each T-connected region; each titled
with its id, det A sign, working mode and area; the design's obstacles drawn hatched on each.
A 3-DOF design's panels are the xy projection (positions reachable with some orientation),
followed, from a new row, by slices of the N-regions at a few orientations (titled with phi).
Size: COLUMNS panels of PANEL_PX square per row.

Each picture carries RENDER_VERSION in a PNG text chunk (png_version.py: `render_version` reads
it back), so a picture kept on disk by an older renderer is recognised and drawn again: bump
RENDER_VERSION whenever a change here (or in regions/pictures.py) changes the picture.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import PathPatch
from matplotlib.path import Path
from shapely.geometry.base import BaseGeometry

from region_engine import RegionModel, mode_name, model_slices, pose_axes, slice_orientations

from . import png_version

COLUMNS = 4
PANEL_PX = 400
DPI = 100
COLOURS = {1: "#2b6cb0", -1: "#c53030", 0: "#4a5568"}


@dataclass(frozen=True)
class Panel:
    title: str
    shapes: tuple[tuple[BaseGeometry, int], ...]  # (shape, det A sign or 0), drawn in order
    background: BaseGeometry  # the workspace's outer bound, in the same view


def _rows(model: RegionModel) -> tuple[int, int]:
    """Rows of the region panels and of the slice panels."""
    regions = 1 + len(model.regions) + len(model.aspects)
    return math.ceil(regions / COLUMNS), math.ceil(len(slice_orientations(model)) / COLUMNS)


def size(model: RegionModel) -> tuple[int, int]:
    """(width, height) in pixels of the picture of this model."""
    return COLUMNS * PANEL_PX, sum(_rows(model)) * PANEL_PX


def _patch(geom: BaseGeometry, **style) -> PathPatch:
    verts, codes = [], []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        for ring in [poly.exterior, *poly.interiors]:
            xy = list(ring.coords)
            verts += xy
            codes += [Path.MOVETO] + [Path.LINETO] * (len(xy) - 2) + [Path.CLOSEPOLY]
    return PathPatch(Path(verts, codes), **style)


def panels(model: RegionModel) -> list[Panel | None]:
    """The panels in grid order (None: an empty cell, where the slices start a new row)."""
    geom = model.geometry
    view = "  (xy projection)" if model.mechanism.dim == 3 else ""
    out: list[Panel | None] = []

    def add(title: str, shape: BaseGeometry, sign: int, area: float) -> None:
        out.append(Panel(f"{title}\narea {area:.3f}{view}", ((shape, sign),), geom.workspace.outer))

    add("W  workspace", geom.workspace.estimate, 0, geom.workspace.areas["estimate"])
    for r, shape in zip(model.regions, geom.regions, strict=True):
        sign = "+" if r.sign > 0 else "-"
        add(f"{r.id}  N-region, det A {sign}", shape.estimate, r.sign, shape.areas["estimate"])
    for a, shape in zip(model.aspects, geom.aspects, strict=True):
        sign = "+" if a.sign > 0 else "-"
        mode = f"mode {mode_name(a.mode)}, " if mode_name(a.mode) else ""  # the 3-RPR has one, unnamed
        add(f"{a.id}  {mode}det A {sign} ({a.region})", shape.estimate, a.sign, shape.areas["estimate"])
    slices = model_slices(model)
    if slices:
        out += [None] * (-len(out) % COLUMNS)
    third = pose_axes(model.mechanism)[-1]
    unit = " rad" if third == "phi" else ""
    for phi, cut in slices:
        shown = tuple((s.estimate, r.sign) for r, s in zip(model.regions, cut.regions, strict=True))
        title = f"slice {third} = {phi:.3f}{unit}: N-regions\narea {cut.workspace.areas['estimate']:.3f}"
        out.append(Panel(title, shown, cut.workspace.outer))
    return out


def render_png(model: RegionModel) -> bytes:
    """The picture of the model's regions (PNG), tagged with png_version.RENDER_VERSION."""
    grid = panels(model)
    width, height = size(model)
    rows = height // PANEL_PX
    fig, axes = plt.subplots(rows, COLUMNS, figsize=(width / DPI, height / DPI), dpi=DPI, squeeze=False)
    lo, hi = model.box
    bases = model.mechanism.describe().get("bases", [])
    free = getattr(model.mechanism, "free_constraints", None)
    obstacles = free.obstacle_shapes() if free is not None else []
    for ax, panel in zip(axes.ravel(), grid + [None] * (rows * COLUMNS - len(grid)), strict=True):
        ax.set_axis_off()
        if panel is None:
            continue
        if not panel.background.is_empty:
            ax.add_patch(_patch(panel.background, facecolor="#edf2f7", edgecolor="#a0aec0", linewidth=0.5))
        for shape, sign in panel.shapes:
            if not shape.is_empty:
                ax.add_patch(_patch(shape, facecolor=COLOURS[sign], edgecolor="black", linewidth=0.4, alpha=0.8))
        for o in obstacles:
            ax.add_patch(_patch(o, facecolor="#2d3748", edgecolor="black", linewidth=0.4, hatch="////", alpha=0.9))
        for b in bases:
            ax.plot(*b, marker="^", color="black", markersize=6)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(panel.title, fontsize=9)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.95, wspace=0.05, hspace=0.25)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={png_version.VERSION_KEY: str(png_version.RENDER_VERSION)})
    plt.close(fig)
    return buf.getvalue()
