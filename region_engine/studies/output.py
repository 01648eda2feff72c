"""Study rows on disk, written as they complete, so a killed study loses only designs in flight.

CSV: one line per row, appended and flushed as it completes (varied values that are lists
are JSON text). Parquet (pyarrow) cannot grow in place, so completed rows also go to a
journal beside it (`<out>.journal.jsonl`, a line each, flushed); the Parquet file is
rewritten atomically (temporary file, then rename) every few seconds and at the end, in
study order, and the journal is removed once the file holds every row. The Parquet
metadata records the study's fingerprint (base design, depth, paths), and a CSV output has
it in a sidecar (`<out>.study`), so `--resume` refuses an output of another study. Resuming
reads the rows already there (Parquet plus journal; a torn last line is dropped) and the runner
skips their designs.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import time
from pathlib import Path
from typing import Any

from .run import ROW_COLUMNS
from .spec import SpecError, StudySpec, point_key

__all__ = ["FORMATS", "RowWriter", "read_rows"]

FORMATS = ("parquet", "csv")
INT_COLUMNS = ("aspects", "n_regions", "cells_evaluated")
TEXT_COLUMNS = ("status", "error")
META_KEY = b"region_engine.study"


def _journal(path: Path) -> Path:
    return path.with_name(path.name + ".journal.jsonl")


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".study")


def _check_csv_study(path: Path, spec: StudySpec) -> None:
    """A CSV output names its study only in the sidecar: refuse a resume without it or with another's."""
    side = _sidecar(path)
    try:
        found = json.loads(side.read_text()).get("study")
    except (OSError, ValueError, AttributeError):
        found = None
    if found is None:
        raise SpecError("out", f"{path} has no readable {side.name}: cannot tell which study wrote it")
    if found != spec.fingerprint():
        raise SpecError("out", f"{path} holds the rows of another study (other base, depth or paths)")


def _kind(values: tuple[Any, ...]) -> str:
    if all(isinstance(v, float) for v in values):
        return "number"
    if all(isinstance(v, list) and all(isinstance(x, float) for x in v) for v in values):
        return "numbers"
    return "json"


def _schema(spec: StudySpec) -> Any:
    import pyarrow as pa

    types = {"number": pa.float64(), "numbers": pa.list_(pa.float64()), "json": pa.string()}
    fields = [pa.field(p.path, types[_kind(p.values)]) for p in spec.parameters]
    for c in ROW_COLUMNS:
        kind = pa.string() if c in TEXT_COLUMNS else pa.int64() if c in INT_COLUMNS else pa.float64()
        fields.append(pa.field(c, kind))
    return pa.schema(fields, metadata={META_KEY: spec.fingerprint().encode()})


def _to_arrow(spec: StudySpec, rows: list[dict[str, Any]]) -> Any:
    import pyarrow as pa

    json_cols = [p.path for p in spec.parameters if _kind(p.values) == "json"]
    rows = [{**r, **{c: json.dumps(r[c]) for c in json_cols}} for r in rows]
    return pa.Table.from_pylist(rows, schema=_schema(spec))


def _read_parquet(path: Path, spec: StudySpec | None) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    meta = table.schema.metadata or {}
    if spec is not None and meta.get(META_KEY) != spec.fingerprint().encode():
        raise SpecError("out", f"{path} holds the rows of another study (other base, depth or paths)")
    rows = table.to_pylist()
    json_cols = [f.name for f in table.schema if f.name not in ROW_COLUMNS and str(f.type) == "string"]
    for r in rows:
        for c in json_cols:
            r[c] = json.loads(r[c])
    return rows


def _cell(text: str, column: str) -> Any:
    if column in TEXT_COLUMNS:
        return text or None
    if text == "":
        return None
    if column in INT_COLUMNS:
        return int(text)
    if column in ROW_COLUMNS:
        return float(text)
    return json.loads(text)


def _read_csv(path: Path, columns: list[str] | None) -> list[dict[str, Any]]:
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        if columns is not None and header != columns:
            raise SpecError("out", f"{path} has columns {header}, this study writes {columns}")
        rows = []
        for line in reader:
            if len(line) != len(header):  # torn last line of a killed run
                continue
            try:
                rows.append({c: _cell(t, c) for c, t in zip(header, line, strict=True)})
            except ValueError:
                continue
        return rows


def _read_journal(path: Path, spec: StudySpec) -> list[dict[str, Any]]:
    rows = []
    with path.open() as f:
        for i, line in enumerate(f):
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue  # torn last line
            if i == 0:
                if obj.get("study") != spec.fingerprint():
                    raise SpecError("out", f"{path} is the journal of another study")
            elif isinstance(obj, dict):
                rows.append(obj)
    return rows


def read_rows(path: str | Path, fmt: str | None = None) -> list[dict[str, Any]]:
    """The rows of a study output (Parquet or CSV, by `fmt` or the file's suffix)."""
    path = Path(path)
    fmt = fmt or ("csv" if path.suffix.lower() == ".csv" else "parquet")
    return _read_csv(path, None) if fmt == "csv" else _read_parquet(path, None)


class RowWriter:
    """Writes a study's rows as they complete; `existing` holds the rows a resume found."""

    def __init__(self, path: str | Path, spec: StudySpec, fmt: str = "parquet", *, resume: bool = False,
                 flush_seconds: float = 5.0) -> None:  # fmt: skip
        if fmt not in FORMATS:
            raise SpecError("format", f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
        self.path, self.spec, self.fmt, self.flush_seconds = Path(path), spec, fmt, flush_seconds
        self.columns = [*spec.paths, *ROW_COLUMNS]
        self.rows: dict[str, dict[str, Any]] = {}
        journal = _journal(self.path)
        if resume:
            found: list[dict[str, Any]] = []
            if self.path.exists():
                if fmt == "csv":
                    _check_csv_study(self.path, spec)
                found += _read_csv(self.path, self.columns) if fmt == "csv" else _read_parquet(self.path, spec)
            if fmt == "parquet" and journal.exists():
                found += _read_journal(journal, spec)
            for r in found:
                self.rows[point_key(r, spec.paths)] = r
        self.existing = dict(self.rows)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "csv":
            _sidecar(self.path).write_text(json.dumps({"study": spec.fingerprint()}) + "\n")
            self._rewrite_csv()
            self._file = self.path.open("a", newline="")
            self._csv = csv.writer(self._file)
        else:
            self._write_parquet()
            self._file = journal.open("w")
            self._file.write(json.dumps({"study": spec.fingerprint()}) + "\n")
            for r in self.rows.values():
                self._file.write(json.dumps(r) + "\n")
            self._file.flush()
        self._last_flush = time.monotonic()

    @property
    def done(self) -> set[str]:
        return set(self.rows)

    def _csv_line(self, row: dict[str, Any]) -> list[str]:
        out = []
        for c in self.columns:
            v = row.get(c)
            if c in ROW_COLUMNS:
                out.append("" if v is None else repr(v) if isinstance(v, float) else str(v))
            else:
                out.append(json.dumps(v))
        return out

    def _rewrite_csv(self) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for r in self._ordered():
                w.writerow(self._csv_line(r))
        os.replace(tmp, self.path)

    def _ordered(self) -> list[dict[str, Any]]:
        order = {point_key(p, self.spec.paths): i for i, p in enumerate(self.spec.points())}
        return sorted(self.rows.values(), key=lambda r: order.get(point_key(r, self.spec.paths), len(order)))

    def _write_parquet(self) -> None:
        import pyarrow.parquet as pq

        tmp = self.path.with_name(self.path.name + ".tmp")
        pq.write_table(_to_arrow(self.spec, self._ordered()), tmp)
        os.replace(tmp, self.path)

    def add(self, row: dict[str, Any]) -> None:
        self.rows[point_key(row, self.spec.paths)] = row
        if self.fmt == "csv":
            self._csv.writerow(self._csv_line(row))
        else:
            self._file.write(json.dumps(row) + "\n")
            if time.monotonic() - self._last_flush >= self.flush_seconds:
                self._write_parquet()
                self._last_flush = time.monotonic()
        self._file.flush()

    def close(self, complete: bool = True) -> None:
        """Final write; the journal goes only when the Parquet file holds every row."""
        self._file.close()
        if self.fmt == "csv":
            self._rewrite_csv()  # study order
            return
        self._write_parquet()
        if complete:
            with contextlib.suppress(FileNotFoundError):
                _journal(self.path).unlink()

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        self.close(complete=exc_type is None)
