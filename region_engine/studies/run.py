"""Running a study: one task per design, serially or on a Dask cluster, one plain row each.

A task gets the design as JSON data and returns a dict of numbers and strings (no model
crosses the wire); it builds in memory and writes no cache unless given a cache
directory (`--cache`). An invalid design, or one whose build fails, is an `error` row
naming the field and the reason, never a crash of the study.
On Dask, a task whose worker dies is run again elsewhere (the scheduler reschedules it;
`retries` covers exceptions); a design that keeps killing workers is left out of the rows
and reported, so `--resume` can try it again.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterable
from typing import Any

from ..errors import DesignError
from ..mechanisms.design import design_from_dict
from ..persistence import load_or_build
from ..regions import geometry
from ..regions.build import build_model
from .indices import design_indices
from .spec import StudySpec, point_key

__all__ = ["INDEX_COLUMNS", "ROW_COLUMNS", "StudyIncomplete", "evaluate_design", "run_study"]

INDEX_COLUMNS = ("aspects", "n_regions", "workspace_area", "n_connectivity", "t_connectivity")
ROW_COLUMNS = ("status", "error", *INDEX_COLUMNS, "build_seconds", "cells_evaluated")


class StudyIncomplete(RuntimeError):
    """Some designs got no row (their tasks failed on the cluster); `failed` maps key -> reason."""

    def __init__(self, failed: dict[str, str]) -> None:
        super().__init__(f"{len(failed)} design(s) got no row: " + "; ".join(list(failed.values())[:3]))
        self.failed = failed


def _empty(status: str, error: str | None) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(ROW_COLUMNS)
    row.update(status=status, error=error)
    return row


def evaluate_design(
    design: dict[str, Any], depth: int, area: str | None = None, cache_dir: str | None = None
) -> dict[str, Any]:
    """Build one design and measure it: the row fields after the varied columns. With
    `cache_dir` (asked for), the model is loaded from or saved to that model cache."""
    try:
        mech = design_from_dict(design)
    except DesignError as exc:
        return _empty("error", f"{exc.field}: {exc.reason}")
    t0 = time.perf_counter()
    try:
        model = build_model(mech, depth) if cache_dir is None else load_or_build(mech, depth, cache_dir)[0]
        row = _empty("ok", None)
        row.update(design_indices(model, area))
    except Exception as exc:  # a failed build is this design's answer, not the study's end
        return _empty("error", f"build: {type(exc).__name__}: {exc}")
    row["build_seconds"] = time.perf_counter() - t0  # build and measure: the task's cost
    row["cells_evaluated"] = int(model.stats.get("cells_evaluated", 0))
    return row


def _task(point: dict[str, Any], design: dict[str, Any], *args: Any) -> dict[str, Any]:
    """(point, design, depth, area, cache_dir) -> the design's row."""
    return {**point, **evaluate_design(design, *args)}


def _worker_task(point: dict[str, Any], design: dict[str, Any], *args: Any) -> dict[str, Any]:
    """On a cluster each worker process is one core: the geometry's thread pool stays at one
    thread, so workers do not compete for cores and the rate per worker is a rate per core."""
    geometry.WORKERS = 1
    return _task(point, design, *args)


def run_study(
    spec: StudySpec,
    client: Any = None,
    *,
    skip: Iterable[str] = (),
    on_row: Callable[[dict[str, Any]], None] | None = None,
    area: str | None = None,
    retries: int = 2,
    cache_dir: str | None = None,
) -> list[dict[str, Any]]:
    """Rows of the designs not in `skip` (keys of `point_key`), in completion order.

    Without a client the designs run here one after the other; with a
    `distributed.Client`, one task per design. `on_row` sees each row as it completes.
    """
    done = set(skip)
    todo = [p for p in spec.points() if point_key(p, spec.paths) not in done]
    rows: list[dict[str, Any]] = []

    def emit(row: dict[str, Any]) -> None:
        rows.append(row)
        if on_row:
            on_row(row)

    if client is None:
        for p in todo:
            emit(_task(p, spec.design(p), spec.depth, area, cache_dir))
        return rows
    from distributed import as_completed

    tag = f"{spec.fingerprint()}-{area}-{cache_dir}"  # a key names everything the task is given
    futures = {}
    for p in todo:
        key = f"design-{hashlib.sha256((tag + point_key(p, spec.paths)).encode()).hexdigest()[:24]}"
        args = (p, spec.design(p), spec.depth, area, cache_dir)
        fut = client.submit(_worker_task, *args, key=key, pure=False, retries=retries)
        futures[fut] = p
    failed: dict[str, str] = {}
    for fut in as_completed(list(futures)):
        if fut.status == "finished":
            emit(fut.result())
        else:
            k = point_key(futures[fut], spec.paths)
            failed[k] = f"{k}: {fut.exception()!r}" if fut.status == "error" else f"{k}: {fut.status}"
        fut.release()
    if failed:
        raise StudyIncomplete(failed)
    return rows
