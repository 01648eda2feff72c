"""All designs this server knows, the default one included: validated, identified by content,
built in child processes, kept in the store and in memory up to a bound (LRU; the default
design's model is never evicted). A design neither built nor failed is queued again at start-up
(the build lock makes that once)."""

from __future__ import annotations

import threading
import time
from collections import Counter, OrderedDict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from region_engine import CacheError, Mechanism, design_from_dict, load, load_or_build

from .. import metrics
from ..problems import ProblemError
from ..settings import MIN_RESOLUTION, Settings, max_resolution
from .builds import run_build
from .entry import Entry, design_id, next_generation
from .service import Service
from .store import Store

RETRY_SECONDS = 5
STARTING_RETRY = "2"  # seconds: Retry-After while the default model is being built at start-up


class Registry:
    """`default`: the default design's service, loaded before serving; or None, and then the
    default design (`mech` at `depth`) is built first, in a child process as registered ones
    are, and served once it is loaded (memory-mapped from the cache)."""

    def __init__(
        self, settings: Settings, default: Service | None, mech: Mechanism | None = None, depth: int | None = None
    ) -> None:
        self.settings = settings
        self._t0 = time.perf_counter()
        self._tmp = None
        if settings.cache_dir is None:  # no store: registered designs live as long as the process
            self._tmp = TemporaryDirectory(prefix="feasibility-")
        self.cache = Path(self._tmp.name if self._tmp else settings.cache_dir)
        self.store = Store(self.cache)
        self._lock = threading.RLock()
        self._entries: dict[str, Entry] = {}
        self._models: OrderedDict[str, Service] = OrderedDict()
        self._loading: dict[str, threading.Lock] = {}  # one model load per design at a time
        self._pool = ThreadPoolExecutor(max_workers=settings.build_workers, thread_name_prefix="build")
        self._procs: dict[str, tuple[int, Any]] = {}  # id -> (generation, process) of the running builds
        self._pending: Counter[str] = Counter()  # id -> builds this process submitted that have not ended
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
        for mid in self.store.ids():  # every design in the store; builds queued for those neither built nor failed
            entry = self._from_disk(mid)
            if entry is not None and entry.status == "queued":
                self._submit(entry)

    # ------------------------------------------------------------------ entries
    def _from_disk(self, mid: str) -> Entry | None:
        entry = self.store.read(mid)
        if entry is None:
            return None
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
            and not self._pending[mid]
            and self.store.built(entry.mech, entry.resolution)  # another worker built it
        ):
            entry.status, entry.progress = "ready", 1.0
        return entry

    def list(self) -> list[Entry]:
        for mid in self.store.ids():
            if mid not in self._entries:
                self._from_disk(mid)
        with self._lock:
            return sorted(self._entries.values(), key=lambda e: (not e.default, e.created, e.id))

    # ----------------------------------------------------------------- register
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
        known = self.get(mid)
        if known is not None and known.status == "ready" and not known.default and self.loaded(mid) is None:
            try:  # a stored model that no longer loads (corrupt) is rebuilt now, not at its first query
                self.service(mid)
            except ProblemError:
                pass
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
                self.store.failed_file(mid).unlink(missing_ok=True)
            entry = Entry(mid, mech, resolution)
            try:
                self.store.write(entry)
            except OSError as exc:
                raise ProblemError(507, f"the design store {self.store.designs} cannot take it ({exc.strerror}); "
                                   "nothing was registered", None, "insufficient-storage") from None  # fmt: skip
            self._entries[mid] = entry
        if self.store.built(mech, resolution):
            entry.status, entry.progress = "ready", 1.0
        else:
            self._submit(entry)
        return entry, True

    def _retry_default(self, entry: Entry) -> None:
        """The default design's failed build, queued again in the same entry (no second entry, as
        at start-up: no cell limit or time budget); its model is served once loaded. Called under
        the lock, on a failed entry: its old build has ended."""
        entry.status, entry.progress, entry.phase, entry.reason, entry.figures = "queued", 0.0, None, None, {}
        entry.generation = next_generation()
        self._submit(entry)

    # ------------------------------------------------------------------- builds
    def _running(self) -> int:
        return sum(e.status == "building" for e in self._entries.values())

    def _submit(self, entry: Entry) -> None:
        metrics.BUILDS.labels("queued").inc()
        with self._lock:
            self._pending[entry.id] += 1
        self._pool.submit(self._build, entry)

    def _build(self, entry: Entry) -> None:
        try:
            self._run(entry)
        finally:
            with self._lock:
                self._pending[entry.id] -= 1

    def _run(self, entry: Entry) -> None:
        if entry.cancelled or self._closed:
            return
        entry.status, entry.progress = "building", 0.0

        def started(proc: Any) -> None:
            with self._lock:
                self._procs[entry.id] = (entry.generation, proc)

        try:
            outcome = run_build(entry, self.cache, self.settings, lambda: self._closed, started)
        finally:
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
                self.store.remove_model(entry)
        if kind == "done" and entry.default:
            kind, value = self._load_default(entry, value)
        elif kind == "unsaved":  # the store could not take the model (a full disk)
            kind, value = self._default_in_memory(entry, value) if entry.default else ("failed", value)
        if kind == "done":
            entry.status, entry.progress, entry.figures = "ready", 1.0, value
        elif kind == "failed":
            entry.status, entry.reason = "failed", str(value)
            try:  # the default design is not in the store: its failure lasts as long as the process
                if not entry.default:
                    self.store.write_failed(entry.id, entry.reason)
            except OSError:
                pass
        metrics.BUILDS.labels("ready" if kind == "done" else kind).inc()

    def _load_default(self, entry: Entry, figures: dict[str, Any]) -> tuple[str, Any]:
        """The default design's model, built by its child: mapped from the cache and served."""
        try:
            model = load(self.cache, entry.mech, entry.resolution)
        except CacheError as exc:
            return "failed", str(exc)
        if model is None:
            return "failed", "the build process saved no model"
        source, warnings = figures.get("source", "built"), list(figures.get("warnings", []))
        svc = Service(model, self.settings, source, warnings, time.perf_counter() - self._t0, self.cache)
        return "done", {**figures, "startup_seconds": round(self._serve_default(svc), 3)}

    def _default_in_memory(self, entry: Entry, reason: str) -> tuple[str, Any]:
        """The store could not take the default design's model: built again here (in this
        thread, at the server's priority) and served from memory, with the reason as a warning
        on /ready, since nothing else would serve the default routes."""

        def progress(fraction: float, cells: int, phase: str) -> None:
            entry.progress, entry.phase = max(entry.progress, float(fraction)), phase

        entry.progress, entry.phase = 0.0, None
        try:
            model, source, warnings = load_or_build(entry.mech, entry.resolution, None, progress=progress)
            model.geometry  # noqa: B018  (the shapes the regions routes serve, computed before serving)
        except Exception as exc:  # as in a build process: reported, never raised into the pool
            return "failed", f"build error: {type(exc).__name__}: {exc}"
        warnings = [f"{reason}; served from memory (built in the server process), not kept for a restart", *warnings]
        svc = Service(model, self.settings, source, warnings, time.perf_counter() - self._t0, None)
        return "done", {"source": source, "warnings": warnings, "startup_seconds": round(self._serve_default(svc), 3)}

    def _serve_default(self, svc: Service) -> float:
        """Serve the default design from `svc` (first in the LRU, never evicted); its start-up seconds."""
        svc.warm_soon()
        with self._lock:
            self._models[self.default_id] = svc
            self._models.move_to_end(self.default_id, last=False)
            metrics.MODELS.set(len(self._models))
        return svc.startup_seconds

    # ------------------------------------------------------------------- delete
    def delete(self, mid: str) -> bool:
        entry = self.get(mid)
        if entry is None:
            return False
        if entry.default:
            raise ProblemError(409, "the default design (FEASIBILITY_MANIPULATOR) cannot be deleted", "id",
                               "default-design")  # fmt: skip
        entry.cancelled = True
        with self._lock:  # the files first: a get() in between must not find the design on disk again
            self.store.forget(mid)
            self._entries.pop(mid, None)
            self._models.pop(mid, None)
            metrics.MODELS.set(len(self._models))
        self.store.remove_model(entry)
        return True

    # ------------------------------------------------------------------- models
    def loaded(self, mid: str) -> Service | None:
        """The design's service if its model is in memory (no disk I/O: safe on the event loop)."""
        with self._lock:
            svc = self._models.get(mid)
            if svc is not None and mid != self.default_id:
                self._models.move_to_end(mid)
            return svc

    @property
    def default_service(self) -> Service | None:
        """The default design's service once its model is served (None while it builds)."""
        return self.loaded(self.default_id)

    def starting(self) -> tuple[str, str, dict[str, str] | None, dict[str, Any]]:
        """While the default design's model is not served yet: (detail, problem kind, headers,
        extra problem members: state, progress, phase)."""
        entry = self.default
        extra = {"state": entry.status, "progress": round(entry.progress, 4), "phase": entry.phase}
        if entry.status == "failed":
            return f"the default design's model failed to build: {entry.reason}", "build-failed", None, extra
        phase = f", {entry.phase}" if entry.phase else ""
        state = f"{entry.status} ({entry.progress:.0%}{phase})"
        detail = f"the default design's model is {state}; retry after a few seconds"
        return detail, "building", {"Retry-After": STARTING_RETRY}, extra

    def service(self, mid: str) -> Service:
        """The ready design's service (model in memory, LRU); 404 / 409 / 503 problems otherwise. A
        model not in memory is loaded outside the registry lock (one load per design at a time), so
        a load never holds up other designs' requests."""
        svc = self.loaded(mid)
        if svc is not None:
            return svc
        if mid == self.default_id:
            detail, kind, headers, _ = self.starting()
            raise ProblemError(503, detail, None, kind, headers)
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
            if entry.status != "ready":  # its model was found unusable meanwhile: being rebuilt
                raise self._rebuilding(mid, "its stored model was unusable")
            t0 = time.perf_counter()
            try:
                model = load(self.cache, entry.mech, entry.resolution)
            except CacheError as exc:  # corrupt (a flipped byte, a truncated file): built again
                self._rebuild(entry)
                raise self._rebuilding(mid, str(exc)) from None
            if model is None:
                self._rebuild(entry)
                raise self._rebuilding(mid, "its stored model is gone")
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

    def _rebuild(self, entry: Entry) -> None:
        """Queue a ready design whose stored model cannot be served for a new build (a new
        generation; its child's load_or_build replaces the stored model)."""
        with self._lock:
            if entry.status == "ready":
                entry.status, entry.progress, entry.phase, entry.figures = "queued", 0.0, None, {}
                entry.generation = next_generation()
                self._submit(entry)

    @staticmethod
    def _rebuilding(mid: str, why: str) -> ProblemError:
        return ProblemError(409, f"design {mid} is being rebuilt: {why}", "id", "not-built",
                            headers={"Retry-After": str(RETRY_SECONDS)})  # fmt: skip

    def close(self) -> None:
        self._closed = True
        self._pool.shutdown(wait=True, cancel_futures=True)
        if self._tmp is not None:
            self._tmp.cleanup()
