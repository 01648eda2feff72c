"""What a build's child process runs. Kept free of heavy imports at module level: the spawned
child imports this module to find its target, and it must lower its CPU priority before it
imports numpy and the engine (that import alone is a second of CPU the requests need more)."""

from __future__ import annotations

import os
import time
from typing import Any


def build_child(
    design: dict[str, Any],
    resolution: int,
    cache: str,
    max_cells: int | None,
    conn: Any,
    priority: str = "idle",
    derived: bool = False,
) -> None:
    """Build (or load) and save the model, reporting ("progress", fraction, phase), then ("done",
    figures), ("unsaved", reason) or ("failed", reason) on `conn`. `max_cells` None: no bound
    (the default design). `derived`: also write the regions' GeoJSON and picture beside the model
    (app/registry/derived.py; phase "pictures", the last 20% of the progress)."""
    if priority != "normal":
        os.nice(19)  # queries first: the lowest priority of the normal policy, then, where Linux allows it,
    if priority == "idle":  # the idle policy: a build uses only the CPU that requests (and all else) leave idle
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except (AttributeError, OSError):
            pass
    from region_engine import design_from_dict, load_or_build, model_dir

    class TooManyCells(Exception):
        pass

    share = 0.8 if derived else 1.0  # of the progress for the model, the rest for its pictures

    def progress(fraction: float, cells: int, phase: str) -> None:
        if max_cells is not None and cells > max_cells:
            raise TooManyCells(f"more than {max_cells} cells evaluated (FEASIBILITY_MAX_CELLS)")
        conn.send(("progress", share * fraction, phase))

    try:
        t0 = time.perf_counter()
        mech = design_from_dict(design)
        model, source, warnings = load_or_build(mech, resolution, cache, progress=progress)
        if not (model_dir(cache, mech, resolution) / "meta.json").exists():  # kept in this process only
            conn.send(("unsaved", "; ".join(warnings) or "the model was not saved"))
            return
        if derived:
            from .derived import write_derived

            try:
                write_derived(model, model_dir(cache, mech, resolution),
                              lambda f: conn.send(("progress", share + (1 - share) * f, "pictures")))  # fmt: skip
            except OSError as exc:  # a full or read-only cache: the server draws them on demand
                warnings.append(f"regions' pictures not kept beside the model ({exc.strerror or exc})")
        stats = model.stats
        figures = {
            "source": source,
            "seconds": round(time.perf_counter() - t0, 3),
            "cells_evaluated": int(stats.get("cells_evaluated", sum(t.evaluations for t in model.trees))),
            "leaves": int(sum(len(t.label) for t in model.trees)),
            "aspects": len(model.aspects),
            "regions": len(model.regions),
        }
        conn.send(("done", {**figures, "warnings": warnings} if warnings else figures))  # e.g. a corrupt cache rebuilt
    except TooManyCells as exc:
        conn.send(("failed", str(exc)))
    except Exception as exc:  # a bug or a design the engine cannot build: report it, never hang
        conn.send(("failed", f"build error: {type(exc).__name__}: {exc}"))
