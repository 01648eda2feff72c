"""Which renderer drew a picture: RENDER_VERSION in a PNG text chunk. Apart from render.py so
that reading a stored picture does not import matplotlib (half a second at a first request).
Bump RENDER_VERSION whenever a change in render.py (or regions/pictures.py) changes the picture."""

from __future__ import annotations

import io

from PIL import Image

RENDER_VERSION = 3  # 1: the panels of regions and aspects; 2: a 3-DOF design's slices (issue 11); 3: no empty mode
VERSION_KEY = "regions-render-version"


def render_version(data: bytes) -> int | None:
    """The RENDER_VERSION a picture was drawn with (None: not a PNG of this renderer, or older)."""
    try:
        with Image.open(io.BytesIO(data)) as img:
            return int(img.info[VERSION_KEY]) if img.format == "PNG" else None
    except (OSError, KeyError, ValueError, SyntaxError):
        return None
