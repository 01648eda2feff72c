"""A region's certified inner cells as a VTK unstructured grid (.vtu, via meshio) for ParaView:
hexahedra over (x, y, phi) for a 3-DOF design, quads over (x, y) for a planar one, with a cell
field `aspect` (the number k of aspect Tk each cell belongs to)."""

from __future__ import annotations

import os
import tempfile

import meshio
import numpy as np

from region_engine import RegionModel

MEDIA_TYPE = "application/vnd.vtk.vtu"
# VTK corner order: the lower face counter-clockwise, then the upper face
_QUAD = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
_HEX = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])


def region_aspects(model: RegionModel, region_id: str) -> list[int]:
    """Aspect indices of a region id (W, N1.., T1..); KeyError for an unknown id."""
    if region_id == "W":
        return list(range(len(model.aspects)))
    for r in model.regions:
        if r.id == region_id:
            return list(r.aspects)
    for i, a in enumerate(model.aspects):
        if a.id == region_id:
            return [i]
    raise KeyError(region_id)


def region_mesh(model: RegionModel, region_id: str) -> meshio.Mesh:
    """The inner (inside) leaves of the region's aspects, one cell each. Aspects of different
    working modes may overlap in pose space: their cells are all kept, each with its aspect."""
    dim = model.mechanism.dim
    corners = _HEX if dim == 3 else _QUAD
    points, aspect = [], []
    for a in region_aspects(model, region_id):
        sheet = model.aspects[a].sheet
        ids = np.flatnonzero(model.aspect_of[sheet] == a)
        lo, hi = model.trees[sheet].bounds(ids)
        pts = lo[:, None, :] + corners[None, :, :] * (hi - lo)[:, None, :]
        points.append(pts.reshape(-1, dim))
        aspect.append(np.full(len(ids), int(model.aspects[a].id.lstrip("T")), np.int32))
    pts = np.concatenate(points) if points else np.zeros((0, dim))
    if dim == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    n = len(pts) // len(corners)
    cells = np.arange(n * len(corners), dtype=np.int64).reshape(n, len(corners))
    kind = "hexahedron" if dim == 3 else "quad"
    data = np.concatenate(aspect) if aspect else np.zeros(0, np.int32)
    return meshio.Mesh(pts, [(kind, cells)], cell_data={"aspect": [data]})


def write_vtu(mesh: meshio.Mesh, path: str | os.PathLike[str]) -> None:
    meshio.write(path, mesh, file_format="vtu")


def vtu_bytes(mesh: meshio.Mesh) -> bytes:
    """The .vtu file's bytes (meshio writes to a path: through a temporary file)."""
    fd, tmp = tempfile.mkstemp(suffix=".vtu")
    os.close(fd)
    try:
        write_vtu(mesh, tmp)
        with open(tmp, "rb") as f:
            return f.read()
    finally:
        os.unlink(tmp)


__all__ = ["MEDIA_TYPE", "region_aspects", "region_mesh", "vtu_bytes", "write_vtu"]
