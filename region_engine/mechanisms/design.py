"""Mechanism designs as data: validated JSON files -> mechanism objects.

One registry maps a design file's `kind` to its schema (a pydantic model with a
`build()` that returns the mechanism); adding a mechanism is its module plus one line
here. Errors name the offending field and the reason (DesignError.field / .reason), so
the service can refuse to start with a message instead of a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import DesignError
from .five_bar import PAPER_DESIGN, FiveBarDesign
from .mechanism import Mechanism
from .three_rpr import ThreeRPRDesign
from .three_rrr import ThreeRRRDesign

DESIGNS: dict[str, type[BaseModel]] = {
    "five-bar": FiveBarDesign,
    "3-RPR": ThreeRPRDesign,
    "3-RRR": ThreeRRRDesign,
}

__all__ = ["DESIGNS", "DesignError", "design_from_dict", "load_design", "paper_design"]


def design_from_dict(data: Any) -> Mechanism:
    if not isinstance(data, dict):
        raise DesignError("design", "must be a JSON object")
    kind = data.get("kind", "five-bar")
    schema = DESIGNS.get(kind) if isinstance(kind, str) else None
    if schema is None:
        known = ", ".join(repr(k) for k in DESIGNS)
        raise DesignError("kind", f"unknown mechanism kind {kind!r} (known: {known})")
    try:
        return schema.model_validate(data).build()  # type: ignore[attr-defined]
    except ValidationError as exc:
        err = exc.errors()[0]
        cause = err.get("ctx", {}).get("error")
        if isinstance(cause, DesignError):  # a validator that knows which field is at fault
            raise DesignError(cause.field, cause.reason) from None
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
