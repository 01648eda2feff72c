"""What is derived once from a model and kept beside it in its cache directory: the regions'
picture (regions.png) and the GeoJSON collections without a slice (kind x bound). A build
process writes them with the model, so a registered design's first GET of its regions reads a
file instead of drawing in the server; the server writes what it draws itself too."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from region_engine import RegionModel

from ..formats.geojson import GEOJSON_VERSION, features

KINDS = (None, "workspace", "n-connected", "t-connected", "obstacle")
BOUNDS = ("estimate", "inner", "outer")
PICTURE = "regions.png"


def geojson_file(folder: Path, kind: str | None, bound: str) -> Path:
    return folder / f"regions-g{GEOJSON_VERSION}-{kind or 'all'}-{bound}.geojson"


def collection(model: RegionModel, kind: str | None, bound: str) -> bytes:
    body = {"type": "FeatureCollection", "features": features(model, kind, bound)}
    return json.dumps(body, separators=(",", ":")).encode()


def write_atomic(path: Path, data: bytes) -> None:
    """Publish `data` at `path` by rename; an OSError (a read-only or full cache) leaves nothing."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_derived(model: RegionModel, folder: Path, progress: Any = None) -> None:
    """Serialise every collection and draw the picture into the model's folder, those not there
    yet (by this GEOJSON_VERSION and RENDER_VERSION); `progress(fraction)` after each."""
    from ..formats.png_version import RENDER_VERSION, render_version
    from ..formats.render import render_png

    jobs = [(k, b) for k in KINDS for b in BOUNDS]
    for i, (kind, bound) in enumerate(jobs):
        path = geojson_file(folder, kind, bound)
        if not path.exists():
            write_atomic(path, collection(model, kind, bound))
        if progress is not None:
            progress(0.5 * (i + 1) / len(jobs))
    picture = folder / PICTURE
    if not picture.exists() or render_version(picture.read_bytes()) != RENDER_VERSION:
        write_atomic(picture, render_png(model))
    if progress is not None:
        progress(1.0)
