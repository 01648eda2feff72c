"""One registered design and what is known of its build; its content id."""

from __future__ import annotations

import hashlib
import itertools
import json
import time
from dataclasses import dataclass, field
from typing import Any

from region_engine import Mechanism

_GENERATIONS = itertools.count(1)  # each registration (and each retry) of a design is a new build generation


def design_id(design: dict[str, Any], resolution: int) -> str:
    """Content hash of the normalised design (the mechanism's own description) and resolution."""
    text = json.dumps({"design": design, "resolution": resolution}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def next_generation() -> int:
    return next(_GENERATIONS)


@dataclass
class Entry:
    """One design and what is known of its build."""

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
    generation: int = field(default_factory=next_generation)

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
