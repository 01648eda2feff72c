"""Engine errors that carry the offending input field (of a query or a design), for callers to report."""

from __future__ import annotations


class QueryError(ValueError):
    """A request the engine refuses: `field` names the input, `reason` says why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class DesignError(ValueError):
    """A design file the engine refuses: `field` names the entry, `reason` says why; `errors`
    lists every (field, reason) found, this one first."""

    def __init__(self, field: str, reason: str, errors: list[tuple[str, str]] | None = None) -> None:
        self.errors = errors or [(field, reason)]
        super().__init__("; ".join(f"{f}: {r}" for f, r in self.errors))
        self.field = field
        self.reason = reason
