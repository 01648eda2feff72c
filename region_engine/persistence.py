"""Save and load built models: one directory per design + depth, arrays as `.npy` files
(memory-mapped on load, so every process serving the model shares one copy in the page
cache), metadata in JSON with each array file's SHA-256.

A model directory is written under a temporary name and published by one rename, so no
reader ever sees half a model; a file that does not match its checksum (truncated, corrupt,
another version) is never served: load() raises CacheError and the caller rebuilds. Builds
take an exclusive lock file (flock), so processes starting together on an empty cache build
the model once: the others wait and load it.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
import shapely

from .mechanisms.mechanism import Mechanism
from .paving.labels import is_connected
from .paving.tree import CellTree
from .regions.aspects import Aspect
from .regions.corridors import LEVELS
from .regions.geometry import BOUNDS, RegionGeometry, Shape
from .regions.kept_necks import NeckBoxes
from .regions.model import NRegion, RegionModel
from .regions.pictures import model_geometry
from .regions.transitions import Transition
from .regions.volumes import aspect_parts, compute_volumes, seed_parts

# 6: the neck proofs' inside children (5: connected leaves and the aspects of their parts; 4: aspects
# joined across the phi seam)
FORMAT = 6
META = "meta.json"
NECK_ARRAYS = ("level", "index", "start", "to")  # a sheet's kept neck children (regions/kept_necks.py)


class CacheError(Exception):
    """A cached model exists but cannot be trusted."""


def model_key(mech: Mechanism, depth: int) -> str:
    text = json.dumps({"design": mech.describe(), "depth": depth, "format": FORMAT}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def model_dir(cache_dir: str | Path, mech: Mechanism, depth: int) -> Path:
    """Where the model of this design and depth lives (it may not exist yet)."""
    return Path(cache_dir) / f"model-{model_key(mech, depth)}"


def paths(cache_dir: str | Path, mech: Mechanism, depth: int) -> tuple[Path, Path]:
    """(model directory, its metadata file)."""
    d = model_dir(cache_dir, mech, depth)
    return d, d / META


def _shapes(geom: RegionGeometry) -> list[Shape]:
    return [geom.workspace, *geom.aspects, *geom.regions]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _arrays(model: RegionModel) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    for s, t in enumerate(model.trees):
        arrays[f"s{s}_level"], arrays[f"s{s}_index"], arrays[f"s{s}_label"] = t.level, t.index, t.label
        arrays[f"s{s}_aspect"] = model.aspect_of[s]
        arrays[f"s{s}_part"] = model.part_of[s]
    for s, kept in enumerate(model.neck_boxes):  # a plan's way through necks (plan_cells.py)
        for name in NECK_ARRAYS:
            arrays[f"s{s}_neck_{name}"] = getattr(kept, name)
    wkb = [shapely.to_wkb(sh.get(b)) for sh in _shapes(model.geometry) for b in BOUNDS]
    arrays["wkb"] = np.frombuffer(b"".join(wkb), dtype=np.uint8)
    arrays["wkb_len"] = np.asarray([len(w) for w in wkb], dtype=np.int64)
    # the volumes' aspect parts (computed for the volumes anyway): slices and pictures of a loaded
    # 3-DOF model would otherwise redo their exact check of every boundary cell (tens of seconds)
    parts = aspect_parts(model)
    dim = model.mechanism.dim
    arrays["parts_outer"] = np.concatenate([np.zeros(0, np.int64), *(p.outer for p in parts)])
    arrays["parts_outer_len"] = np.asarray([len(p.outer) for p in parts], dtype=np.int64)
    arrays["parts_sub"] = np.concatenate([np.zeros((0, dim), np.int64), *(p.sub for p in parts)])
    arrays["parts_sub_len"] = np.asarray([len(p.sub) for p in parts], dtype=np.int64)
    return arrays


def _meta(model: RegionModel, files: dict[str, str]) -> dict[str, Any]:
    return {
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
        "files": files,
    }


def save(model: RegionModel, cache_dir: str | Path) -> Path:
    """Write the model (and its geometry) into a temporary directory, then publish it by
    renaming; returns the model directory. A model already there is replaced."""
    final = model_dir(cache_dir, model.mechanism, model.depth)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.", suffix=".tmp"))
    try:
        tmp.chmod(0o755)
        files = {}
        for name, arr in _arrays(model).items():
            path = tmp / f"{name}.npy"
            np.save(path, np.ascontiguousarray(arr), allow_pickle=False)
            files[path.name] = _sha256(path)
        (tmp / META).write_text(json.dumps(_meta(model, files)))
        for path in tmp.iterdir():
            with path.open("rb") as f:
                os.fsync(f.fileno())
        _publish(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def _publish(tmp: Path, final: Path) -> None:
    """Rename tmp to final; an existing (e.g. corrupt) final is moved aside first. Readers that
    mapped the old files keep them until they close them."""
    if final.exists():
        old = final.with_name(f".{final.name}.{os.getpid()}.{threading.get_ident()}.old")
        os.rename(final, old)
        shutil.rmtree(old, ignore_errors=True)
    os.rename(tmp, final)


def load(cache_dir: str | Path, mech: Mechanism, depth: int) -> RegionModel | None:
    """The cached model for this design and depth, arrays memory-mapped read-only; None if
    absent; CacheError if untrustworthy."""
    folder = model_dir(cache_dir, mech, depth)
    if not folder.exists():
        return None
    try:
        meta = json.loads((folder / META).read_text())
        if not isinstance(meta, dict) or not isinstance(meta.get("files"), dict):
            raise ValueError("no file list")
        for name, digest in meta["files"].items():
            if _sha256(folder / name) != digest:
                raise CacheError(f"checksum mismatch for {folder.name}/{name}")
    except (OSError, ValueError) as exc:
        raise CacheError(f"unreadable cache {folder.name}: {exc}") from None
    if meta.get("format") != FORMAT or meta.get("design") != mech.describe() or meta.get("depth") != depth:
        raise CacheError(f"{folder.name} was built for another design, depth or format")
    try:
        # np.asarray: a plain ndarray view of the map (a memmap subclass slows every small operation)
        z = {Path(n).stem: np.asarray(np.load(folder / n, mmap_mode="r", allow_pickle=False)) for n in meta["files"]}
        return _from_arrays(mech, depth, meta, z)
    except (KeyError, ValueError, IndexError, OSError, shapely.errors.GEOSException) as exc:
        raise CacheError(f"malformed cache {folder.name}: {exc}") from None


def _from_arrays(mech: Mechanism, depth: int, meta: dict[str, Any], z: dict[str, np.ndarray]) -> RegionModel:
    lo, hi = (np.asarray(v, dtype=float) for v in meta["box"])
    trees, aspect_of, part_of = [], [], []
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
        aspect_of.append(z[f"s{s}_aspect"])
        part = z[f"s{s}_part"]
        rows = len(trees[-1].label) if is_connected(trees[-1].label).any() else 0
        if part.shape != (rows, 2) or aspect_of[-1].shape != (len(trees[-1].label),):
            raise ValueError(f"sheet {s}: aspects or connected parts do not match its leaves")
        part_of.append(part)
    necks = tuple(_neck_boxes(z, s, t) for s, t in enumerate(trees)) if "s0_neck_level" in z else ()
    aspects = tuple(
        Aspect(a["id"], tuple(a["mode"]), a["sign"], a["sheet"], a["area"], a["region"]) for a in meta["aspects"]
    )
    for arr in (*aspect_of, *part_of):
        if len(arr) and not -1 <= int(arr.min()) <= int(arr.max()) < len(aspects):
            raise ValueError("a leaf's aspect out of range")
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
    model = RegionModel(
        mechanism=mech,
        depth=depth,
        modes=mech.modes,
        trees=tuple(trees),
        aspect_of=tuple(aspect_of),
        part_of=tuple(part_of),
        neck_boxes=necks,
        aspects=aspects,
        transitions=transitions,
        regions=regions,
        stats=dict(meta.get("stats", {})),
        precomputed_geometry=geometry,
        geometry_fn=model_geometry,
        precomputed_volumes=meta.get("volumes"),
        volumes_fn=compute_volumes,
    )
    if "parts_outer" in z:  # absent: computed again when needed
        outer = _pieces(z["parts_outer"], z["parts_outer_len"], n_a)
        sub = _pieces(z["parts_sub"], z["parts_sub_len"], n_a)
        for a, o, u in zip(aspects, outer, sub, strict=True):
            leaves, cells = len(trees[a.sheet].label), 2 ** (depth + 1)  # sub-cells: at most depth + 1
            if (len(o) and not 0 <= int(o.min()) <= int(o.max()) < leaves) or u.shape[1:] != (mech.dim,):
                raise ValueError("aspect parts out of range")
            if len(u) and not 0 <= int(u.min()) <= int(u.max()) < cells:
                raise ValueError("aspect parts out of range")
        seed_parts(model, outer, sub)
    return model


def _neck_boxes(z: dict[str, np.ndarray], s: int, tree: CellTree) -> NeckBoxes:
    """Sheet s's kept neck children and their links, checked: below the deepest cells, within the
    box, links to children after them or to the sheet's inside leaves."""
    kept = NeckBoxes(*(z[f"s{s}_neck_{name}"] for name in NECK_ARRAYS))
    level, index, start, to = kept.level, kept.index, kept.start, kept.to
    k = len(level)
    if level.ndim != 1 or index.shape != (k, tree.dim) or start.shape != (k + 1,) or to.ndim != 1:
        raise ValueError(f"sheet {s}: neck children do not match")
    if k and not (tree.depth < int(level.min()) and int(level.max()) <= tree.depth + LEVELS):
        raise ValueError(f"sheet {s}: neck children out of range")
    if k and ((index < 0).any() or (index >= (1 << level.astype(np.int64))[:, None]).any()):
        raise ValueError(f"sheet {s}: neck children out of range")
    if int(start[0]) != 0 or int(start[-1]) != len(to) or (np.diff(start) < 0).any():
        raise ValueError(f"sheet {s}: neck links do not match")
    child, other = kept.links()
    leaf = -1 - other[other < 0]
    if (other >= k).any() or ((other >= 0) & (other <= child)).any() or (leaf >= len(tree.label)).any():
        raise ValueError(f"sheet {s}: neck links out of range")
    return kept


def _pieces(flat: np.ndarray, lengths: np.ndarray, n: int) -> list[np.ndarray]:
    """`flat` cut into n consecutive pieces of the given lengths (ValueError if they do not add up)."""
    ends = np.cumsum(lengths)
    if len(lengths) != n or int(ends[-1] if n else 0) != len(flat) or (lengths < 0).any():
        raise ValueError("aspect parts do not match the aspects")
    return [flat[e - k : e] for e, k in zip(ends.tolist(), lengths.tolist(), strict=True)]


def _lock_path(cache_dir: str | Path, mech: Mechanism, depth: int) -> Path:
    return model_dir(cache_dir, mech, depth).with_suffix(".lock")


def _locked(path: Path, wait: bool) -> IO[str] | None:
    """The lock file at `path`, open and exclusively locked (None when `wait` is False and
    another process holds it). The file locked must still be the one at `path`: `remove_lock`
    unlinks it under the lock, and a process that opened it before then locks it again."""
    while True:
        f = path.open("a")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            f.close()
            return None
        try:
            current = os.stat(path).st_ino == os.fstat(f.fileno()).st_ino
        except FileNotFoundError:
            current = False
        if current:
            return f
        f.close()


@contextmanager
def build_lock(cache_dir: str | Path, mech: Mechanism, depth: int) -> Iterator[None]:
    """Exclusive lock for building this model (blocks while another process holds it)."""
    path = _lock_path(cache_dir, mech, depth)
    path.parent.mkdir(parents=True, exist_ok=True)
    f = _locked(path, wait=True)
    assert f is not None
    try:
        yield
    finally:
        f.close()  # releases the lock


def is_building(cache_dir: str | Path, mech: Mechanism, depth: int) -> bool:
    """Whether some process holds the build lock of this model now (asking leaves no file)."""
    path = _lock_path(cache_dir, mech, depth)
    try:
        with path.open("r") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            return False
    except BlockingIOError:
        return True
    except OSError:
        return False


def remove_lock(cache_dir: str | Path, mech: Mechanism, depth: int) -> bool:
    """Remove the model's lock file (its design deleted) unless a build holds it now: then False."""
    path = _lock_path(cache_dir, mech, depth)
    if not path.exists():
        return True
    try:
        f = _locked(path, wait=False)
    except OSError:
        return False
    if f is None:
        return False
    try:
        path.unlink(missing_ok=True)
    finally:
        f.close()
    return True


def load_or_build(
    mech: Mechanism,
    depth: int,
    cache_dir: str | Path | None,
    background: bool = False,
    progress: Callable[..., None] | None = None,
) -> tuple[RegionModel, str, list[str]]:
    """The model from cache if trustworthy, else built and saved (if the cache is writable).

    The build holds the model's lock file: a second process asking for the same model waits
    and then loads what the first saved. With background=True a built model's geometry and
    its save happen in a thread (still holding the lock), so the model answers queries at
    once. `progress(fraction, cells evaluated, phase)` follows the build's phases (regions.build.
    BuildProgress; the volumes, geometry and save too unless background). Returns (model,
    "cache" or "built", warnings); a failed save appends a warning when it happens.
    """
    from .regions.build import BuildProgress, build_model, finish_model

    warnings: list[str] = []
    report = BuildProgress(progress, mech.dim)
    if cache_dir is None:
        return build_model(mech, depth, progress=report), "built", warnings
    try:
        model = load(cache_dir, mech, depth)
        if model is not None:
            return model, "cache", warnings
    except CacheError as exc:
        warnings.append(f"{exc}; rebuilding")
    try:
        lock = build_lock(cache_dir, mech, depth)
        lock.__enter__()
    except OSError as exc:
        warnings.append(_unwritable(cache_dir, exc))
        return build_model(mech, depth, progress=report), "built", warnings
    try:
        try:  # another process may have built it while we waited for the lock
            model = load(cache_dir, mech, depth)
            if model is not None:
                lock.__exit__(None, None, None)
                return model, "cache", warnings
        except CacheError:
            pass
        _remove_leftovers(cache_dir, mech, depth)
        model = build_model(mech, depth, progress=report)
    except BaseException:
        lock.__exit__(None, None, None)
        raise

    def save_and_unlock() -> None:
        try:
            if not background:
                finish_model(model, report)
                report("save")
            _save_quietly(model, cache_dir, warnings)
            if not background:
                report("save", 1.0)
        finally:
            lock.__exit__(None, None, None)

    if background:
        threading.Thread(target=save_and_unlock, daemon=True).start()
    else:
        save_and_unlock()
    return model, "built", warnings


def _remove_leftovers(cache_dir: str | Path, mech: Mechanism, depth: int) -> None:
    """Temporary directories of this model left by a killed build (we hold its lock: no one
    else is writing them)."""
    final = model_dir(cache_dir, mech, depth)
    for tmp in final.parent.glob(f".{final.name}.*.tmp"):
        shutil.rmtree(tmp, ignore_errors=True)


def _unwritable(cache_dir: str | Path, exc: OSError) -> str:
    """Why the cache did not take the model (numpy's short writes carry no errno: the free space says it)."""
    try:
        free = f", {shutil.disk_usage(cache_dir).free / 1e6:.1f} MB free"
    except OSError:
        free = ""
    return f"cache directory {cache_dir} is not writable ({exc.strerror or exc}{free}); model kept in memory only"


def _save_quietly(model: RegionModel, cache_dir: str | Path, warnings: list[str]) -> None:
    try:
        save(model, cache_dir)
    except OSError as exc:
        warnings.append(_unwritable(cache_dir, exc))
