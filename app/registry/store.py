"""The registry's store: the cache directory. `designs/<id>.json` per registered design,
`designs/<id>.failed.json` once its build failed, the model directory of
`region_engine.persistence` once it is built. So a restarted server (or another worker) finds
every registered design and its state."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import threading
from pathlib import Path
from typing import Any

from region_engine import DesignError, Mechanism, design_from_dict, is_building, model_dir, remove_lock

from .entry import Entry


def atomic_json(path: Path, data: Any) -> None:
    """Write `data` as JSON to `path`, published by rename (a reader sees all of it or nothing);
    on an error (a full disk) nothing is left behind."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class Store:
    def __init__(self, cache: Path) -> None:
        self.cache = cache
        self.designs = cache / "designs"

    def design_file(self, mid: str) -> Path:
        return self.designs / f"{mid}.json"

    def failed_file(self, mid: str) -> Path:
        return self.designs / f"{mid}.failed.json"

    def ids(self) -> list[str]:
        """Ids of the registered designs on disk, sorted."""
        if not self.designs.exists():
            return []
        return sorted(p.stem for p in self.designs.glob("*.json") if not p.name.endswith(".failed.json"))

    def built(self, mech: Mechanism, resolution: int) -> bool:
        return (model_dir(self.cache, mech, resolution) / "meta.json").exists()

    def write(self, entry: Entry) -> None:
        data = {"design": entry.mech.describe(), "resolution": entry.resolution, "created": entry.created}
        atomic_json(self.design_file(entry.id), data)

    def write_failed(self, mid: str, reason: str) -> None:
        atomic_json(self.failed_file(mid), {"reason": reason})

    def read(self, mid: str) -> Entry | None:
        """The design's entry as the disk has it (status ready, failed, building or queued), or None."""
        try:
            data = json.loads(self.design_file(mid).read_text())
            mech = design_from_dict(data["design"])
            entry = Entry(mid, mech, int(data["resolution"]), created=float(data.get("created", 0)))
        except (OSError, ValueError, KeyError, TypeError, DesignError):
            return None
        failed = self.failed_file(mid)
        if self.built(mech, entry.resolution):
            entry.status, entry.progress = "ready", 1.0
        elif failed.exists():
            entry.status = "failed"
            try:
                entry.reason = json.loads(failed.read_text()).get("reason")
            except (OSError, ValueError):
                entry.reason = "build failed"
        elif is_building(self.cache, mech, entry.resolution):
            entry.status = "building"
        return entry

    def forget(self, mid: str) -> None:
        """Remove the design's files (not its model)."""
        for path in (self.design_file(mid), self.failed_file(mid)):
            path.unlink(missing_ok=True)

    def remove_model(self, entry: Entry) -> None:
        """Remove the design's model folder (renamed aside first, so no reader maps half of it)
        and its lock file, unless a build still holds it (its end removes them again)."""
        remove_lock(self.cache, entry.mech, entry.resolution)
        folder = model_dir(self.cache, entry.mech, entry.resolution)
        if folder.exists():
            aside = folder.with_name(f".{folder.name}.{os.getpid()}.{threading.get_ident()}.deleted")
            try:
                os.rename(folder, aside)
                shutil.rmtree(aside, ignore_errors=True)
            except OSError:
                pass
