"""What the running service holds per design: the read-only model and answers derived from
it once (GeoJSON bodies, plain and gzipped; the PNG, also on disk beside the model)."""

from __future__ import annotations

import gzip
import json
import tempfile
import threading
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from region_engine import (
    CacheError,
    Mechanism,
    RegionModel,
    load,
    load_design,
    load_or_build,
    locate,
    mode_name,
    model_dir,
    model_key,
    paper_design,
    warm,
    warmed,
)

from ..formats.geojson import GEOJSON_VERSION, features
from ..settings import Settings
from .derived import BOUNDS, KINDS, PICTURE, geojson_file, write_atomic

SLICES = 32  # orientation slices kept per design (each a few GeoJSON bodies)


def default_mechanism(settings: Settings) -> Mechanism:
    """The design the routes without /manipulators/{id} serve (FEASIBILITY_MANIPULATOR)."""
    return load_design(settings.manipulator) if settings.manipulator else paper_design()


def cache_writable(cache_dir: Path | None) -> bool:
    """Whether a build process could save a model there (else the default model is built here)."""
    if cache_dir is None:
        return False
    try:
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=cache_dir):
            return True
    except OSError:
        return False


@dataclass(frozen=True)
class Body:
    """A serialised response body, with its gzip form and its entity tag."""

    raw: bytes
    gz: bytes
    etag: str


@dataclass
class Service:
    model: RegionModel
    settings: Settings
    source: str
    warnings: list[str]
    startup_seconds: float
    cache_dir: Path | None = None
    _cache: dict[tuple[str, str | None, str], Body | None] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def warm_soon(self) -> None:
        """Start building the small-task lookup table and loading the compiled kernels in the
        background, unless done or under way (cheap: called by every point-to-point request).
        The default design warms at start-up; a registered one at its first query, not when its
        build lands (its table build would contend with the requests being served then)."""
        if not warmed(self.model):
            warm(self.model, background=True)

    @classmethod
    def start(cls, settings: Settings, background: bool = True) -> Service:
        """Load or build the default design's model (background: geometry and save in a thread)."""
        t0 = time.perf_counter()
        mech = default_mechanism(settings)
        model, source, warnings = load_or_build(mech, settings.depth(mech), settings.cache_dir, background=background)
        if not model.has_geometry and settings.cache_dir is None:
            threading.Thread(target=lambda: model.geometry, daemon=True).start()
        cache = Path(settings.cache_dir) if settings.cache_dir is not None else None
        return cls(model, settings, source, warnings, time.perf_counter() - t0, cache)

    @classmethod
    def cached(cls, settings: Settings) -> Service | None:
        """The default design's service if its model is in the cache (memory-mapped), else None
        (absent, being built by another process, or untrustworthy: a build replaces it)."""
        if settings.cache_dir is None:
            return None
        t0 = time.perf_counter()
        mech = default_mechanism(settings)
        try:
            model = load(settings.cache_dir, mech, settings.depth(mech))
        except CacheError:
            return None
        if model is None:
            return None
        return cls(model, settings, "cache", [], time.perf_counter() - t0, Path(settings.cache_dir))

    @cached_property
    def key(self) -> str:
        """The model's hash (its cache key): the entity tag of everything derived from it."""
        return model_key(self.model.mechanism, self.model.depth)

    @property
    def folder(self) -> Path | None:
        """The model's cache directory, where what is derived from it is kept (None: no cache)."""
        if self.cache_dir is None:
            return None
        return model_dir(self.cache_dir, self.model.mechanism, self.model.depth)

    def geojson(
        self, kind: str | None, bound: str, feature_id: str | None = None, phi: float | None = None
    ) -> Body | None:
        """Serialised FeatureCollection (or one Feature), computed once per key (a collection
        without a slice read from the model's folder when its build wrote it there); `phi`: the
        slice of a 3-DOF design at that orientation (the last SLICES slices are kept)."""
        lo, hi = self.model.box
        if phi is not None and not lo[2] <= phi < hi[2]:  # inside the box: as given (wrapping adds rounding)
            phi = float(self.model.trees[0].wrap(np.array([[0.0, 0.0, phi]]))[0, 2])
        suffix = "" if phi is None else f"@{phi!r}"
        key = ("one" if feature_id else "all", (feature_id or kind or "") + suffix, bound)
        with self._lock:
            if key not in self._cache:
                if phi is not None:
                    slices = [k for k in self._cache if "@" in (k[1] or "")]
                    for old in slices[: max(0, len(slices) - SLICES + 1)]:
                        del self._cache[old]
                raw = self._stored_collection(kind, bound) if feature_id is None and phi is None else None
                if raw is None and feature_id is None:
                    raw = json.dumps({"type": "FeatureCollection", "features": features(self.model, kind, bound, phi)},
                                     separators=(",", ":")).encode()  # fmt: skip
                elif raw is None:
                    match = [f for f in features(self.model, None, bound, phi) if f["id"] == feature_id]
                    raw = json.dumps(match[0], separators=(",", ":")).encode() if match else None
                if raw is None:
                    self._cache[key] = None
                else:
                    tag = f'"{self.key}-{key[0]}-{key[1] or "all"}-{bound}-g{GEOJSON_VERSION}"'
                    self._cache[key] = Body(raw, gzip.compress(raw, compresslevel=6, mtime=0), tag)
            return self._cache[key]

    def _stored_collection(self, kind: str | None, bound: str) -> bytes | None:
        if self.folder is None or kind not in KINDS or bound not in BOUNDS:
            return None
        try:
            return geojson_file(self.folder, kind, bound).read_bytes()
        except OSError:
            return None

    def png(self) -> bytes:
        """The picture of the regions (render.py), drawn once per model and renderer version: kept
        in memory and in the model's cache directory (its build draws it there), where other
        workers and later starts find it. A file there drawn by another RENDER_VERSION (an older
        renderer) is drawn again and replaced."""
        from ..formats.png_version import RENDER_VERSION, render_version

        with self._lock:
            hit = self._cache.get(("png", None, ""))
            if hit is not None:
                return hit.raw
            path = self.folder / PICTURE if self.folder is not None else None
            try:
                data: bytes | None = path.read_bytes() if path is not None else None
            except OSError:
                data = None
            if data is not None and render_version(data) != RENDER_VERSION:
                data = None
            if data is None:
                from ..formats.render import render_png  # matplotlib: imported only to draw

                data = render_png(self.model)
                if path is not None and path.parent.exists():
                    try:
                        write_atomic(path, data)
                    except OSError:
                        pass  # a read-only cache: the picture stays in memory
            self._cache[("png", None, "")] = Body(data, b"", self.png_etag)
            return data

    @property
    def png_etag(self) -> str:
        """The picture's entity tag: the model and the renderer's version (a client holding an
        older renderer's picture gets the new one, not 304)."""
        from ..formats.png_version import RENDER_VERSION

        return f'"{self.key}-png-r{RENDER_VERSION}"'

    @cached_property
    def home(self) -> dict[str, Any] | None:
        """A configuration to draw the mechanism in: centre of the largest aspect's largest cell
        (None for a model without an inside cell)."""
        model = self.model
        if not model.aspects:
            return None
        a = max(range(len(model.aspects)), key=lambda i: model.aspects[i].area_inner)
        sheet = model.aspects[a].sheet
        tree = model.trees[sheet]
        cells = np.flatnonzero(model.aspect_of[sheet] == a)
        if len(cells) == 0:  # no aspect holds an inside cell (only connected leaves' parts)
            return None
        lo, hi = tree.bounds(cells[np.argmax(tree.volume(cells))][None])
        point = 0.5 * (lo + hi)
        loc = locate(model, point)
        return {"point": point[0].tolist(), "joints": loc.joints[0, sheet].tolist(), "aspect": model.aspects[a].id,
                "working_mode": mode_name(model.modes[sheet])}  # fmt: skip

    def ready(self) -> dict[str, Any]:
        stats = self.model.stats
        return {
            "status": "ready",
            "source": self.source,
            "startup_seconds": round(self.startup_seconds, 4),
            "build_seconds": stats.get("build_seconds"),
            "cells_evaluated": int(stats.get("cells_evaluated", sum(t.evaluations for t in self.model.trees))),
            "leaves": int(sum(len(t.label) for t in self.model.trees)),
            "aspects": len(self.model.aspects),
            "regions": len(self.model.regions),
            "geometry_ready": self.model.has_geometry,
            "small_tasks_compiled": warmed(self.model),
            "warnings": self.warnings,
        }
