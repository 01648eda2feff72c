"""Mechanism designs as data: validated JSON files -> mechanism objects.

One registry maps a design file's `kind` to its schema (a pydantic model with a
`build()` that returns the mechanism); adding a mechanism is its module plus one line
here. Errors name the offending field and the reason (DesignError.field / .reason), so
the service can refuse to start with a message instead of a traceback.
"""

from __future__ import annotations

import difflib
import json
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from ..errors import DesignError
from .delta import DeltaDesign
from .five_bar import PAPER_DESIGN, FiveBarDesign
from .mechanism import Mechanism
from .three_rpr import ThreeRPRDesign
from .three_rrr import ThreeRRRDesign

DESIGNS: dict[str, type[BaseModel]] = {
    "five-bar": FiveBarDesign,
    "3-RPR": ThreeRPRDesign,
    "3-RRR": ThreeRRRDesign,
    "delta": DeltaDesign,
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
        errors = _errors(exc, schema, data)
        raise DesignError(*errors[0], errors=errors) from None


def _errors(exc: ValidationError, schema: type[BaseModel], data: dict[str, Any]) -> list[tuple[str, str]]:
    """Every (field, reason) of a refused design, unknown keys first (most often a misspelling:
    the closest known field is suggested, and a required field missing beside a key that looks
    like it says so)."""
    known = [*schema.model_fields]
    unknown = [k for k in data if isinstance(k, str) and k not in known]
    found: list[tuple[str, str]] = []
    for err in exc.errors():
        cause = err.get("ctx", {}).get("error")
        if isinstance(cause, DesignError):  # a validator that knows which field is at fault
            found.append((cause.field, cause.reason))
            continue
        loc = [str(p) for p in err["loc"]]
        field, reason = ".".join(loc) or "design", err["msg"]
        if err["type"] == "extra_forbidden" and len(loc) == 1:
            near = difflib.get_close_matches(loc[0], known, n=1, cutoff=0.6)
            hint = f"; did you mean {near[0]!r}?" if near else f" (known: {', '.join(known)})"
            reason = f"unknown field{hint}"
        elif err["type"] == "missing" and len(loc) == 1:
            near = difflib.get_close_matches(loc[0], unknown, n=1, cutoff=0.6)
            reason += f" (the design has {near[0]!r}: misspelt?)" if near else ""
        found.append((field, reason))
    found.sort(key=lambda e: not e[1].startswith("unknown field"))
    return found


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
