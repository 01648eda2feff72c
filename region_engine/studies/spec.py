"""A design study as data: a base design, parameters to vary by path into it, and a resolution.

    {"base": {...design...},
     "vary": {"distal": {"values": [[4, 4], [5, 5]]},          # a path may name a whole list
              "bases[1][0]": {"values": [5, 7]},
              "proximal[0]": {"from": 6, "to": 9, "steps": 4}},
     "depth": 10}                                                # default DEFAULT_STUDY_DEPTH

The designs are the full grid over the values (last parameter fastest), or, with
`"samples": N`, a Latin hypercube of N designs drawn with `"seed"` (default 0): each
range is cut into N equal strata and every stratum is used once; a values list is
stratified over its entries. Errors name the spec field and the reason (`SpecError`).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DEFAULT_STUDY_DEPTH", "Parameter", "SpecError", "StudySpec", "apply_path", "parse_path"]

DEFAULT_STUDY_DEPTH = 8  # coarse: smallest cell 1/256 of the workspace box per axis
MAX_DEPTH = 14
MAX_DESIGNS = 1_000_000
_STEP = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


class SpecError(ValueError):
    """A study spec the engine refuses: `field` names the entry, `reason` says why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


def parse_path(path: str) -> tuple[str | int, ...]:
    """`bases[1][0]` -> ("bases", 1, 0); `a.b[2]` -> ("a", "b", 2)."""
    steps: list[str | int] = []
    pos = 0
    while pos < len(path):
        m = _STEP.match(path, pos)
        if not m or ((pos == 0) == m.group(0).startswith(".") and m.group(1) is not None):
            raise SpecError(f"vary.{path}", f"not a path at character {pos + 1} (use name, name[i], name.key)")
        steps.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if not steps or not isinstance(steps[0], str):
        raise SpecError(f"vary.{path}", "a path starts with a field name of the design")
    return tuple(steps)


def apply_path(design: Any, steps: tuple[str | int, ...], value: Any) -> None:
    """Set design[steps...] = value in place; the path must exist in the design."""
    node = design
    for i, step in enumerate(steps):
        if isinstance(step, int):
            ok = isinstance(node, list) and step < len(node)
        else:
            ok = isinstance(node, dict) and step in node
        if not ok:
            raise KeyError(i)
        if i == len(steps) - 1:
            node[step] = value
        else:
            node = node[step]


def _normal(value: Any) -> Any:
    """JSON-like value with every number a float, so that 5 and 5.0 are one design."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ValueError("numbers must be finite")
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_normal(v) for v in value]
    raise ValueError(f"unsupported value {value!r}")


@dataclass(frozen=True)
class Parameter:
    """One varied path: its values (grid) or its range (for sampling)."""

    path: str
    steps: tuple[str | int, ...]
    values: tuple[Any, ...]  # grid values, normalised
    lo: Any = None  # range ends (numbers or equal-shape lists), None for a values list
    hi: Any = None

    def sample(self, u: np.ndarray) -> list[Any]:
        """Values at stratified positions u in [0, 1)."""
        if self.lo is None:
            return [self.values[min(int(x * len(self.values)), len(self.values) - 1)] for x in u]
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        return [_normal((lo + x * (hi - lo)).tolist()) for x in u]


def _parameter(path: str, entry: Any) -> Parameter:
    field = f"vary.{path}"
    steps = parse_path(path)
    if not isinstance(entry, dict):
        raise SpecError(field, 'must be {"values": [...]} or {"from": a, "to": b, "steps": n}')
    keys = set(entry)
    try:
        if keys == {"values"}:
            vals = entry["values"]
            if not isinstance(vals, list) or not vals:
                raise SpecError(f"{field}.values", "must be a non-empty list")
            norm = tuple(_normal(v) for v in vals)
            if len({json.dumps(v) for v in norm}) != len(norm):
                raise SpecError(f"{field}.values", "lists a value twice")
            return Parameter(path, steps, norm)
        if keys == {"from", "to", "steps"}:
            lo, hi, n = _normal(entry["from"]), _normal(entry["to"]), entry["steps"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise SpecError(f"{field}.steps", "must be an integer >= 1")
            a, b = np.asarray(lo, float), np.asarray(hi, float)
            if a.shape != b.shape or a.dtype == object:
                raise SpecError(field, "'from' and 'to' must be numbers or lists of numbers of one shape")
            grid = [_normal(v.tolist()) for v in np.linspace(a, b, n)] if n > 1 else [lo]
            if len({json.dumps(v) for v in grid}) != n:
                raise SpecError(field, "'from' equals 'to' with more than one step")
            return Parameter(path, steps, tuple(grid), lo, hi)
    except ValueError as exc:
        if isinstance(exc, SpecError):
            raise
        raise SpecError(field, str(exc)) from None
    raise SpecError(field, f'needs exactly "values", or "from", "to" and "steps" (got {sorted(keys)})')


@dataclass(frozen=True)
class StudySpec:
    base: dict[str, Any]
    parameters: tuple[Parameter, ...]
    depth: int = DEFAULT_STUDY_DEPTH
    samples: int | None = None
    seed: int = 0

    @classmethod
    def from_dict(cls, data: Any) -> StudySpec:
        if not isinstance(data, dict):
            raise SpecError("study", "must be a JSON object")
        unknown = set(data) - {"base", "vary", "depth", "samples", "seed"}
        if unknown:
            raise SpecError(sorted(unknown)[0], "unknown field (known: base, vary, depth, samples, seed)")
        base = data.get("base")
        if not isinstance(base, dict):
            raise SpecError("base", "must be a design object")
        vary = data.get("vary")
        if not isinstance(vary, dict) or not vary:
            raise SpecError("vary", "must be an object of at least one path -> values or range")
        params = tuple(_parameter(p, e) for p, e in vary.items())
        for p in params:
            try:
                apply_path(copy.deepcopy(base), p.steps, p.values[0])
            except KeyError as exc:
                missing = p.path if exc.args[0] == 0 else f"{p.path} (from step {exc.args[0] + 1})"
                raise SpecError(f"vary.{p.path}", f"the base design has no entry {missing}") from None
        depth = data.get("depth", DEFAULT_STUDY_DEPTH)
        if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= MAX_DEPTH:
            raise SpecError("depth", f"must be an integer in 1..{MAX_DEPTH}")
        samples = data.get("samples")
        if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
            raise SpecError("samples", "must be an integer >= 1")
        if samples is not None and samples > MAX_DESIGNS:
            raise SpecError("samples", f"at most {MAX_DESIGNS} designs per study")
        seed = data.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError("seed", "must be an integer >= 0")
        spec = cls(base=copy.deepcopy(base), parameters=params, depth=depth, samples=samples, seed=seed)
        if spec.size > MAX_DESIGNS:
            raise SpecError("vary", f"{spec.size} designs; at most {MAX_DESIGNS} per study")
        return spec

    @classmethod
    def load(cls, path: str | Path) -> StudySpec:
        try:
            data = json.loads(Path(path).read_text())
        except OSError as exc:
            raise SpecError("path", f"cannot read {path}: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise SpecError("study", f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
        return cls.from_dict(data)

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(p.path for p in self.parameters)

    @property
    def size(self) -> int:
        if self.samples is None:
            return math.prod(len(p.values) for p in self.parameters)
        return len(self.points())  # a sample drawn twice from values lists is one design

    def points(self) -> list[dict[str, Any]]:
        """The varied values of every design, in study order."""
        if self.samples is None:
            combos = itertools.product(*(p.values for p in self.parameters))
            return [dict(zip(self.paths, c, strict=True)) for c in combos]
        rng = np.random.default_rng(self.seed)
        n = self.samples
        cols = [p.sample((rng.permutation(n) + rng.random(n)) / n) for p in self.parameters]
        unique = {point_key(dict(zip(self.paths, c, strict=True)), self.paths): c for c in zip(*cols, strict=True)}
        return [dict(zip(self.paths, c, strict=True)) for c in unique.values()]

    def design(self, point: dict[str, Any]) -> dict[str, Any]:
        """The base design with the point's values written in."""
        d = copy.deepcopy(self.base)
        for p in self.parameters:
            apply_path(d, p.steps, copy.deepcopy(point[p.path]))
        return d

    def fingerprint(self) -> str:
        """Hash of what decides the rows (base and depth), stored with the output for --resume."""
        text = json.dumps({"base": self.base, "depth": self.depth, "paths": self.paths}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def point_key(point: dict[str, Any], paths: tuple[str, ...]) -> str:
    """A design's identity within a study: its varied values, normalised."""
    return json.dumps([_normal(point[p]) for p in paths])
