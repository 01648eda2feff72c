"""What the running service holds: the read-only model and answers derived from it once."""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from region_engine import RegionModel, load_design, load_or_build, paper_design

from .geojson import features
from .settings import Settings


@dataclass
class Service:
    model: RegionModel
    settings: Settings
    source: str
    warnings: list[str]
    startup_seconds: float
    _cache: dict[tuple[str, str | None, str], bytes] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @classmethod
    def start(cls, settings: Settings) -> Service:
        t0 = time.perf_counter()
        mech = load_design(settings.manipulator) if settings.manipulator else paper_design()
        model, source, warnings = load_or_build(mech, settings.resolution, settings.cache_dir, background=True)
        if not model.has_geometry and settings.cache_dir is None:
            threading.Thread(target=lambda: model.geometry, daemon=True).start()
        return cls(model, settings, source, warnings, time.perf_counter() - t0)

    def geojson(self, kind: str | None, bound: str, feature_id: str | None = None) -> bytes | None:
        """Serialised FeatureCollection (or one Feature), computed once per key."""
        key = ("one" if feature_id else "all", feature_id or kind, bound)
        with self._lock:
            if key not in self._cache:
                feats = features(self.model, kind if not feature_id else None, bound)
                if feature_id:
                    match = [f for f in feats if f["id"] == feature_id]
                    if not match:
                        return None
                    body: Any = match[0]
                else:
                    body = {"type": "FeatureCollection", "features": feats}
                self._cache[key] = json.dumps(body, separators=(",", ":")).encode()
            return self._cache[key]

    def png(self) -> bytes:
        """The picture of the regions (render.py), drawn once."""
        from .render import render_png

        with self._lock:
            if ("png", None, "") not in self._cache:
                self._cache[("png", None, "")] = render_png(self.model)
            return self._cache[("png", None, "")]

    @cached_property
    def home(self) -> dict[str, Any]:
        """A configuration to draw the mechanism in: centre of the largest aspect's largest cell."""
        import numpy as np

        from region_engine import locate, mode_name

        model = self.model
        a = max(range(len(model.aspects)), key=lambda i: model.aspects[i].area_inner)
        sheet = model.aspects[a].sheet
        tree = model.trees[sheet]
        cells = np.flatnonzero(model.aspect_of[sheet] == a)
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
            "warnings": self.warnings,
        }
