"""Save and load built models: arrays in .npz, metadata in JSON, keyed by design + depth.

The JSON holds the npz's SHA-256; a file that does not match (truncated, corrupt,
another version) is never served: load() raises CacheError and the caller rebuilds.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from .mechanisms.mechanism import Mechanism
from .paving.tree import CellTree
from .regions.aspects import Aspect
from .regions.geometry import BOUNDS, RegionGeometry, Shape
from .regions.model import NRegion, RegionModel
from .regions.pictures import model_geometry
from .regions.transitions import Transition
from .regions.volumes import compute_volumes

FORMAT = 1


class CacheError(Exception):
    """A cached model exists but cannot be trusted."""


def model_key(mech: Mechanism, depth: int) -> str:
    text = json.dumps({"design": mech.describe(), "depth": depth, "format": FORMAT}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def paths(cache_dir: str | Path, mech: Mechanism, depth: int) -> tuple[Path, Path]:
    base = Path(cache_dir) / f"model-{model_key(mech, depth)}"
    return base.with_suffix(".npz"), base.with_suffix(".json")


def _shapes(geom: RegionGeometry) -> list[Shape]:
    return [geom.workspace, *geom.aspects, *geom.regions]


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save(model: RegionModel, cache_dir: str | Path) -> Path:
    """Write the model (and its geometry) atomically; returns the npz path."""
    npz_path, meta_path = paths(cache_dir, model.mechanism, model.depth)
    npz_path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for s, t in enumerate(model.trees):
        arrays[f"s{s}_level"], arrays[f"s{s}_index"], arrays[f"s{s}_label"] = t.level, t.index, t.label
        arrays[f"s{s}_aspect"] = model.aspect_of[s]
    wkb = [shapely.to_wkb(sh.get(b)) for sh in _shapes(model.geometry) for b in BOUNDS]
    arrays["wkb"] = np.frombuffer(b"".join(wkb), dtype=np.uint8)
    arrays["wkb_len"] = np.asarray([len(w) for w in wkb], dtype=np.int64)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    meta = {
        "format": FORMAT,
        "design": model.mechanism.describe(),
        "depth": model.depth,
        "box": [model.box[0].tolist(), model.box[1].tolist()],
        "evaluations": [int(t.evaluations) for t in model.trees],
        "stats": {k: v for k, v in model.stats.items() if isinstance(v, int | float | str)},
        "aspects": [
            {
                "id": a.id,
                "mode": list(a.mode),
                "sign": a.sign,
                "sheet": a.sheet,
                "area": a.area_inner,
                "region": a.region,
            }
            for a in model.aspects
        ],
        "transitions": [
            {"a": t.a, "b": t.b, "leg": t.leg, "point": list(t.point), "joints": list(t.joints)}
            for t in model.transitions
        ],
        "regions": [
            {"id": r.id, "sign": r.sign, "aspects": list(r.aspects), "area": r.area_inner} for r in model.regions
        ],
        "volumes": model.volumes,
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    _atomic_write(npz_path, data)
    _atomic_write(meta_path, json.dumps(meta).encode())
    return npz_path


def load(cache_dir: str | Path, mech: Mechanism, depth: int) -> RegionModel | None:
    """The cached model for this design and depth; None if absent; CacheError if untrustworthy."""
    npz_path, meta_path = paths(cache_dir, mech, depth)
    if not npz_path.exists() and not meta_path.exists():
        return None
    try:
        meta = json.loads(meta_path.read_text())
        data = npz_path.read_bytes()
    except (OSError, ValueError) as exc:
        raise CacheError(f"unreadable cache {npz_path.name}: {exc}") from None
    if not isinstance(meta, dict) or meta.get("sha256") != hashlib.sha256(data).hexdigest():
        raise CacheError(f"checksum mismatch for {npz_path.name}")
    if meta.get("format") != FORMAT or meta.get("design") != mech.describe() or meta.get("depth") != depth:
        raise CacheError(f"{npz_path.name} was built for another design, depth or format")
    try:
        return _from_arrays(mech, depth, meta, np.load(io.BytesIO(data)))
    except (KeyError, ValueError, IndexError, shapely.errors.GEOSException) as exc:
        raise CacheError(f"malformed cache {npz_path.name}: {exc}") from None


def _from_arrays(mech: Mechanism, depth: int, meta: dict[str, Any], z: Any) -> RegionModel:
    lo, hi = (np.asarray(v, dtype=float) for v in meta["box"])
    trees, aspect_of = [], []
    for s in range(len(mech.modes)):
        trees.append(
            CellTree(
                lo,
                hi,
                depth,
                z[f"s{s}_level"],
                z[f"s{s}_index"],
                z[f"s{s}_label"],
                meta["evaluations"][s],
                tuple(getattr(mech, "periodic", ())),
            )
        )
        a = z[f"s{s}_aspect"]
        a.setflags(write=False)
        aspect_of.append(a)
    aspects = tuple(
        Aspect(a["id"], tuple(a["mode"]), a["sign"], a["sheet"], a["area"], a["region"]) for a in meta["aspects"]
    )
    transitions = tuple(
        Transition(t["a"], t["b"], t["leg"], tuple(t["point"]), tuple(t["joints"])) for t in meta["transitions"]
    )
    regions = tuple(NRegion(r["id"], r["sign"], tuple(r["aspects"]), r["area"]) for r in meta["regions"])
    blobs, offset = [], 0
    raw = z["wkb"].tobytes()
    for n in z["wkb_len"]:
        blobs.append(raw[offset : offset + int(n)])
        offset += int(n)
    geoms = shapely.from_wkb(blobs)
    shapes = [Shape(*geoms[i : i + 3]) for i in range(0, len(geoms), 3)]
    n_a = len(aspects)
    geometry = RegionGeometry(workspace=shapes[0], aspects=tuple(shapes[1 : 1 + n_a]), regions=tuple(shapes[1 + n_a :]))
    if len(geometry.regions) != len(regions):
        raise ValueError("geometry does not match the regions")
    stats = dict(meta.get("stats", {}))
    return RegionModel(
        mechanism=mech,
        depth=depth,
        modes=mech.modes,
        trees=tuple(trees),
        aspect_of=tuple(aspect_of),
        aspects=aspects,
        transitions=transitions,
        regions=regions,
        stats=stats,
        precomputed_geometry=geometry,
        geometry_fn=model_geometry,
        precomputed_volumes=meta.get("volumes"),
        volumes_fn=compute_volumes,
    )


def load_or_build(
    mech: Mechanism, depth: int, cache_dir: str | Path | None, background: bool = False
) -> tuple[RegionModel, str, list[str]]:
    """The model from cache if trustworthy, else built and saved (if the cache is writable).

    With background=True a built model's geometry and its save happen in a thread, so
    the model answers queries at once. Returns (model, "cache" or "built", warnings);
    a failed save appends a warning when it happens.
    """
    from .regions.build import build_model

    warnings: list[str] = []
    if cache_dir is not None:
        try:
            model = load(cache_dir, mech, depth)
            if model is not None:
                return model, "cache", warnings
        except CacheError as exc:
            warnings.append(f"{exc}; rebuilding")
    model = build_model(mech, depth)
    if cache_dir is not None:
        if background:
            threading.Thread(target=_save_quietly, args=(model, cache_dir, warnings), daemon=True).start()
        else:
            _save_quietly(model, cache_dir, warnings)
    return model, "built", warnings


def _save_quietly(model: RegionModel, cache_dir: str | Path, warnings: list[str]) -> None:
    try:
        save(model, cache_dir)
    except OSError as exc:
        warnings.append(f"cache directory {cache_dir} is not writable ({exc.strerror}); model kept in memory only")
