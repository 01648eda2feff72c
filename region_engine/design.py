"""Mechanism designs as data: validated JSON files -> mechanism objects.

Errors name the offending field and the reason (DesignError.field / .reason), so the
service can refuse to start with a message instead of a traceback.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .five_bar import PAPER_DESIGN, FiveBar
from .mechanism import Mechanism

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class DesignError(ValueError):
    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class FiveBarDesign(BaseModel):
    """Two bases, proximal then distal length per leg, closed joint limits in radians."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["five-bar"] = "five-bar"
    bases: tuple[tuple[Finite, Finite], tuple[Finite, Finite]]
    proximal: tuple[Positive, Positive]
    distal: tuple[Positive, Positive]
    joint_limits: tuple[tuple[Finite, Finite], tuple[Finite, Finite]]

    @field_validator("joint_limits")
    @classmethod
    def _limits(cls, v: Any) -> Any:
        for j, (lo, hi) in enumerate(v):
            if not lo < hi:
                raise ValueError(f"leg {j + 1}: empty limits, lower {lo} is not below upper {hi}")
            if hi - lo > 2 * math.pi + 1e-12:
                raise ValueError(f"leg {j + 1}: limits span more than a full turn")
        return v

    @model_validator(mode="after")
    def _workspace(self) -> FiveBarDesign:
        if self.bases[0] == self.bases[1]:
            raise ValueError("the two bases coincide")
        lo, hi = self.build().workspace_box()
        if (lo >= hi).any():
            raise ValueError("the legs' reachable sets do not overlap: the workspace is empty")
        return self

    def build(self) -> FiveBar:
        return FiveBar(self.bases, self.proximal, self.distal, self.joint_limits)


def design_from_dict(data: Any) -> Mechanism:
    if not isinstance(data, dict):
        raise DesignError("design", "must be a JSON object")
    kind = data.get("kind", "five-bar")
    if kind != "five-bar":
        raise DesignError("kind", f"unknown mechanism kind {kind!r} (known: 'five-bar')")
    try:
        return FiveBarDesign.model_validate(data).build()
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or "design"
        raise DesignError(field, err["msg"]) from None


def load_design(path: str | Path) -> Mechanism:
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise DesignError("path", f"cannot read {p}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DesignError("design", f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return design_from_dict(data)


def paper_design() -> Mechanism:
    """The five-bar of the paper: L0 = 7, L1 = L3 = 8, L2 = L4 = 5, joints in [0, pi]."""
    return design_from_dict(PAPER_DESIGN)
