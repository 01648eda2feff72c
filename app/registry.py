"""Designs registered over HTTP: validated, identified by content, built in child processes,
kept on disk (the cache directory is the store) and in memory up to a bound (LRU).

The store: `designs/<id>.json` per registered design, `designs/<id>.failed.json` once its
build failed, the model directory of `region_engine.persistence` once it is built. So a
restarted server (or another worker) finds every registered design and its state; a design
neither built nor failed is queued again at start-up (the build lock makes that once).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import multiprocessing as mp
import os
import shutil
import tempfile
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from region_engine import DesignError, Mechanism, design_from_dict, load
from region_engine.persistence import CacheError, is_building, model_dir

from . import metrics
from .build_process import build_child
from .problems import ProblemError
from .service import Service
from .settings import Settings

MAX_RESOLUTION = {2: 12, 3: 8}  # per workspace dimension: beyond it a 2^n-tree is too big to build here
MIN_RESOLUTION = 4
RETRY_SECONDS = 5
POLL_SECONDS = 0.5  # a build's thread wakes this often (cancel, budget): each wake contends for the GIL
_GENERATIONS = itertools.count(1)  # each registration (and each retry) of a design is a new build generation


def design_id(design: dict[str, Any], resolution: int) -> str:
    """Content hash of the normalised design (the mechanism's own description) and resolution."""
    text = json.dumps({"design": design, "resolution": resolution}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def max_resolution(mech: Mechanism) -> int:
    return MAX_RESOLUTION.get(mech.dim, 6)


@dataclass
class Entry:
    """One registered design and what is known of its build."""

    id: str
    mech: Mechanism
    resolution: int
    default: bool = False
    status: str = "queued"  # queued | building | ready | failed
    progress: float = 0.0
    phase: str | None = None  # the build's current phase (region_engine.regions.build.PHASES)
    reason: str | None = None
    created: float = field(default_factory=time.time)
    figures: dict[str, Any] = field(default_factory=dict)
    cancelled: bool = False
    generation: int = field(default_factory=lambda: next(_GENERATIONS))

    def public(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "id": self.id,
            "default": self.default,
            "design": self.mech.describe(),
            "resolution": self.resolution,
            "status": self.status,
            "progress": round(self.progress, 4) if self.status in ("building", "queued") else None,
            "phase": self.phase if self.status == "building" else None,
            "reason": self.reason,
            "created": self.created,
            "build": self.figures or None,
        }
        if self.status != "failed":
            out["reason"] = None
        return out


def _atomic_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f)
    os.replace(tmp, path)


class Registry:
    """All designs this server knows: the default one and the registered ones.

    `default`: the default design's service, loaded before serving; or None, and then the
    default design (`mech` at `depth`) is built first, in a child process as registered ones
    are, and `on_ready(service)` is called once it is loaded (memory-mapped from the cache)."""

    def __init__(
        self,
        settings: Settings,
        default: Service | None,
        mech: Mechanism | None = None,
        depth: int | None = None,
        on_ready: Callable[[Service], None] | None = None,
    ) -> None:
        self.settings = settings
        self._t0 = time.perf_counter()
        self._on_ready = on_ready
        self._tmp = None
        if settings.cache_dir is None:  # no store: registered designs live as long as the process
            self._tmp = tempfile.TemporaryDirectory(prefix="feasibility-")
        self.cache = Path(self._tmp.name if self._tmp else settings.cache_dir)
        self.store = self.cache / "designs"
        self._lock = threading.RLock()
        self._entries: dict[str, Entry] = {}
        self._models: OrderedDict[str, Service] = OrderedDict()
        self._loading: dict[str, threading.Lock] = {}  # one model load per design at a time
        self._pool = ThreadPoolExecutor(max_workers=settings.build_workers, thread_name_prefix="build")
        self._procs: dict[str, tuple[int, Any]] = {}  # id -> (generation, process) of the running builds
        self._closed = False
        if default is not None:
            mech, depth = default.model.mechanism, default.model.depth
        assert mech is not None and depth is not None, "the default design: a service, or its mechanism and depth"
        self.default_id = design_id(mech.describe(), depth)
        self.default = Entry(self.default_id, mech, depth, default=True)
        self._entries[self.default_id] = self.default
        if default is not None:
            self.default.status, self.default.progress = "ready", 1.0
            self.default.figures = {"source": default.source, "seconds": round(default.startup_seconds, 3)}
            self._models[self.default_id] = default
        else:
            self._submit(self.default)  # first in the queue: the routes without an id wait for it
        metrics.MODELS.set(len(self._models))
        self._resume()

    # ------------------------------------------------------------------ store
    def _resume(self) -> None:
        """Entries for every design in the store; builds queued for those neither built nor failed."""
        for path in sorted(self.store.glob("*.json")) if self.store.exists() else []:
            if path.name.endswith(".failed.json"):
                continue
            entry = self._from_disk(path.stem)
            if entry is not None and entry.status == "queued":
                self._submit(entry)

    def _from_disk(self, mid: str) -> Entry | None:
        path = self.store / f"{mid}.json"
        try:
            data = json.loads(path.read_text())
            mech = design_from_dict(data["design"])
            entry = Entry(mid, mech, int(data["resolution"]), created=float(data.get("created", 0)))
        except (OSError, ValueError, KeyError, TypeError, DesignError):
            return None
        failed = self.store / f"{mid}.failed.json"
        if (model_dir(self.cache, mech, entry.resolution) / "meta.json").exists():
            entry.status, entry.progress = "ready", 1.0
        elif failed.exists():
            entry.status = "failed"
            try:
                entry.reason = json.loads(failed.read_text()).get("reason")
            except (OSError, ValueError):
                entry.reason = "build failed"
        elif is_building(self.cache, mech, entry.resolution):
            entry.status = "building"
        with self._lock:
            return self._entries.setdefault(mid, entry)

    def get(self, mid: str) -> Entry | None:
        with self._lock:
            entry = self._entries.get(mid)
        if entry is None and len(mid) == 16 and all(c in "0123456789abcdef" for c in mid):
            entry = self._from_disk(mid)  # registered by another worker, or before a restart
        elif (
            entry is not None
            and not entry.default
            and entry.status in ("queued", "building")
            and mid not in self._procs
        ):
            fresh = self._peek(entry)  # another worker may be building it
            if fresh is not None:
                entry = fresh
        return entry

    def _peek(self, entry: Entry) -> Entry | None:
        if (model_dir(self.cache, entry.mech, entry.resolution) / "meta.json").exists():
            entry.status, entry.progress = "ready", 1.0
        return entry

    def list(self) -> list[Entry]:
        if self.store.exists():
            for path in self.store.glob("*.json"):
                if not path.name.endswith(".failed.json") and path.stem not in self._entries:
                    self._from_disk(path.stem)
        with self._lock:
            return sorted(self._entries.values(), key=lambda e: (not e.default, e.created, e.id))

    # --------------------------------------------------------------- register
    def register(self, data: Any) -> tuple[Entry, bool]:
        """(entry, created): a new design is validated, stored and queued; a known one returned."""
        if not isinstance(data, dict):
            raise ProblemError(422, "body: a design file's JSON object (with an optional 'resolution')", "body")
        data = dict(data)
        resolution = data.pop("resolution", None)
        mech = design_from_dict(data)  # DesignError -> 422 naming the field
        if resolution is None:  # the service's FEASIBILITY_RESOLUTION if set, else the design's default
            resolution = self.settings.depth(mech)
        top = max_resolution(mech)
        if isinstance(resolution, bool) or not isinstance(resolution, int):
            raise ProblemError(422, "resolution: must be an integer (tree depth)", "resolution", "invalid-request")
        if not MIN_RESOLUTION <= resolution <= top:
            raise ProblemError(
                422,
                f"resolution: {resolution} outside {MIN_RESOLUTION}..{top} (the limit for a {mech.dim}-D workspace)",
                "resolution",
                "invalid-request",
            )
        mid = design_id(mech.describe(), resolution)
        with self._lock:
            known = self.get(mid)
            if known is not None and not known.cancelled and known.status != "failed":
                return known, False
            waiting = sum(e.status == "queued" for e in self._entries.values())
            if waiting >= self.settings.build_queue + self.settings.build_workers - self._running():
                raise ProblemError(
                    429, f"{waiting} builds waiting, the queue is full (FEASIBILITY_BUILD_QUEUE); try later", None,
                    "queue-full", headers={"Retry-After": str(RETRY_SECONDS)},
                )  # fmt: skip
            if known is not None and known.default:  # its start-up build failed: built again, in its one entry
                self._retry_default(known)
                return known, True
            if known is not None and known.status == "failed":  # a retry: a new build generation
                (self.store / f"{mid}.failed.json").unlink(missing_ok=True)
            entry = Entry(mid, mech, resolution)
            _atomic_json(self.store / f"{mid}.json",
                         {"design": mech.describe(), "resolution": resolution, "created": entry.created})  # fmt: skip
            self._entries[mid] = entry
        if (model_dir(self.cache, mech, resolution) / "meta.json").exists():
            entry.status, entry.progress = "ready", 1.0
        else:
            self._submit(entry)
        return entry, True

    def _retry_default(self, entry: Entry) -> None:
        """The default design's failed build, queued again in the same entry (no second entry, as
        at start-up: no cell limit or time budget); its model is handed to the default routes once
        loaded (`on_ready`). Called under the lock, on a failed entry: its old build has ended."""
        entry.status, entry.progress, entry.phase, entry.reason, entry.figures = "queued", 0.0, None, None, {}
        entry.generation = next(_GENERATIONS)
        self._submit(entry)

    def _running(self) -> int:
        return sum(e.status == "building" for e in self._entries.values())

    def _submit(self, entry: Entry) -> None:
        metrics.BUILDS.labels("queued").inc()
        self._pool.submit(self._build, entry)

    def _build(self, entry: Entry) -> None:
        if entry.cancelled or self._closed:
            return
        entry.status, entry.progress = "building", 0.0
        # This thread keeps the normal priority: at idle priority any busy process on the machine can
        # preempt it while it holds the GIL, and the event loop would wait for it. The child lowers
        # its own priority first thing.
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe(duplex=False)
        max_cells = None if entry.default else self.settings.max_cells  # the default design: no bounds
        proc = ctx.Process(
            target=build_child,
            args=(entry.mech.describe(), entry.resolution, str(self.cache), max_cells, child),
            daemon=True,
        )
        proc.start()
        child.close()
        with self._lock:
            self._procs[entry.id] = (entry.generation, proc)
        deadline = time.monotonic() + (float("inf") if entry.default else self.settings.build_seconds)
        outcome: tuple[str, Any] | None = None
        try:
            while outcome is None:
                if entry.cancelled or self._closed:
                    outcome = ("cancelled", None)
                elif time.monotonic() > deadline:
                    outcome = ("failed", f"build took more than {self.settings.build_seconds:g} s "
                                         "(FEASIBILITY_BUILD_SECONDS)")  # fmt: skip
                elif parent.poll(POLL_SECONDS):
                    try:
                        kind, value, *phase = parent.recv()
                    except EOFError:
                        proc.join(timeout=1)  # its exit code (a kill: -9), not None before it is reaped
                        outcome = ("failed", f"build process exited ({proc.exitcode})")
                        continue
                    if kind == "progress":
                        entry.progress = max(entry.progress, float(value))
                        entry.phase = phase[0] if phase else entry.phase
                    else:
                        outcome = (kind, value)
                elif not proc.is_alive() and not parent.poll():
                    outcome = ("failed", f"build process exited ({proc.exitcode})")
        finally:
            if proc.is_alive():
                proc.terminate()
            proc.join(timeout=5)
            parent.close()
            with self._lock:
                if self._procs.get(entry.id, (None,))[0] == entry.generation:
                    del self._procs[entry.id]
        self._finish(entry, *outcome)

    def _finish(self, entry: Entry, kind: str, value: Any) -> None:
        """Record a build's outcome. A cancelled (deleted) build removes what it may have
        published, unless the design was registered again meanwhile: that model is the new
        registration's (same content, same folder) and a later generation's to keep."""
        with self._lock:
            if entry.cancelled and self._entries.get(entry.id) is None:
                self._remove_model(entry)
        if kind == "done" and entry.default:
            kind, value = self._load_default(entry, value)
        if kind == "done":
            entry.status, entry.progress, entry.figures = "ready", 1.0, value
        elif kind == "failed":
            entry.status, entry.reason = "failed", str(value)
            try:  # the default design is not in the store: its failure lasts as long as the process
                if not entry.default:
                    _atomic_json(self.store / f"{entry.id}.failed.json", {"reason": entry.reason})
            except OSError:
                pass
        metrics.BUILDS.labels("ready" if kind == "done" else kind).inc()

    def _load_default(self, entry: Entry, figures: dict[str, Any]) -> tuple[str, Any]:
        """The default design's model, built by its child: mapped from the cache and handed over."""
        try:
            model = load(self.cache, entry.mech, entry.resolution)
        except CacheError as exc:
            return "failed", str(exc)
        if model is None:
            return "failed", "the build process saved no model"
        source, warnings = figures.get("source", "built"), list(figures.get("warnings", []))
        svc = Service(model, self.settings, source, warnings, time.perf_counter() - self._t0, self.cache)
        with self._lock:
            self._models[entry.id] = svc
            self._models.move_to_end(entry.id, last=False)
            metrics.MODELS.set(len(self._models))
        if self._on_ready is not None:
            self._on_ready(svc)
        return "done", {**figures, "startup_seconds": round(svc.startup_seconds, 3)}

    # ----------------------------------------------------------------- delete
    def delete(self, mid: str) -> bool:
        entry = self.get(mid)
        if entry is None:
            return False
        if entry.default:
            raise ProblemError(409, "the default design (FEASIBILITY_MANIPULATOR) cannot be deleted", "id",
                               "default-design")  # fmt: skip
        entry.cancelled = True
        with self._lock:  # the files first: a get() in between must not find the design on disk again
            for path in (self.store / f"{mid}.json", self.store / f"{mid}.failed.json"):
                path.unlink(missing_ok=True)
            self._entries.pop(mid, None)
            self._models.pop(mid, None)
            metrics.MODELS.set(len(self._models))
        self._remove_model(entry)
        return True

    def _remove_model(self, entry: Entry) -> None:
        folder = model_dir(self.cache, entry.mech, entry.resolution)
        if folder.exists():
            aside = folder.with_name(f".{folder.name}.{os.getpid()}.{threading.get_ident()}.deleted")
            try:
                os.rename(folder, aside)
                shutil.rmtree(aside, ignore_errors=True)
            except OSError:
                pass

    # ----------------------------------------------------------------- models
    def loaded(self, mid: str) -> Service | None:
        """The design's service if its model is in memory (no disk I/O: safe on the event loop)."""
        with self._lock:
            svc = self._models.get(mid)
            if svc is not None:
                self._models.move_to_end(mid)
            return svc

    def service(self, mid: str) -> Service:
        """The ready design's service (model in memory, LRU); 404 / 409 problems otherwise. A model
        not in memory is loaded outside the registry lock (one load per design at a time), so a
        load never holds up other designs' requests."""
        svc = self.loaded(mid)
        if svc is not None:
            return svc
        entry = self.get(mid)
        if entry is None:
            raise ProblemError(404, f"no design {mid!r} (GET /manipulators lists them)", "id", "unknown-design")
        if entry.status == "failed":
            raise ProblemError(409, f"design {mid} failed to build: {entry.reason}", "id", "build-failed")
        if entry.status != "ready":
            raise ProblemError(
                409,
                f"design {mid} is {entry.status} ({entry.progress:.0%}); retry after a few seconds",
                "id",
                "not-built",
                headers={"Retry-After": str(RETRY_SECONDS)},
            )
        with self._lock:
            loading = self._loading.setdefault(mid, threading.Lock())
        with loading:
            svc = self.loaded(mid)  # loaded by another request meanwhile
            if svc is not None:
                return svc
            t0 = time.perf_counter()
            try:
                model = load(self.cache, entry.mech, entry.resolution)
            except CacheError as exc:
                raise ProblemError(503, f"design {mid}: {exc}", "id", headers={"Retry-After": "5"}) from None
            if model is None:
                with self._lock:
                    entry.status = "queued"
                    self._submit(entry)
                raise ProblemError(409, f"design {mid} is being rebuilt", "id", "not-built",
                                   headers={"Retry-After": str(RETRY_SECONDS)})  # fmt: skip
            svc = Service(model, self.settings, "cache", [], time.perf_counter() - t0, self.cache)
            with self._lock:
                self._models[mid] = svc
                self._models.move_to_end(mid)
                # the bound counts the default model too (never evicted); registered ones go oldest first
                registered = [k for k in self._models if k != self.default_id]
                for k in registered[: max(0, len(self._models) - self.settings.max_models)]:
                    self._models.pop(k)
                metrics.MODELS.set(len(self._models))
            return svc

    def close(self) -> None:
        self._closed = True
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self._tmp is not None:
            self._tmp.cleanup()
