"""What the CLI's commands share: the model of the settings, a task file, the output."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from region_engine import load_design, load_or_build, paper_design

from .progress_bar import BuildProgress
from .settings import Settings


def load_model(settings: Settings, progress: BuildProgress | None = None):
    mech = load_design(settings.manipulator) if settings.manipulator else paper_design()
    model, source, warnings = load_or_build(mech, settings.depth(mech), settings.cache_dir, progress=progress)
    if progress is not None:
        progress.finish()  # before any warning, so it does not land inside a live bar's line
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    return model, source


def write(text: str, out: str | None) -> None:
    if out:
        Path(out).write_text(text)
    else:
        sys.stdout.write(text)


def read_task(path: str) -> dict[str, Any]:
    """A task file: {"points": [...]} or {"curve": {...}} (SystemExit with the reason otherwise)."""
    try:
        task: Any = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SystemExit(f"cannot read task {path}: {exc}") from None
    if not isinstance(task, dict) or ("points" in task) == ("curve" in task):
        raise SystemExit("a task file holds either {'points': [...]} or {'curve': {...}}")
    return task
