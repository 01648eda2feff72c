"""Design studies: spec, serial and Dask runs, error rows, a killed worker, the CLI, --resume.

Small depths (6-8) keep the builds fast; one LocalCluster of 2 worker processes is shared
by the module and closed after; the worker-kill test starts its own.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from reference import Design, workspace_components, workspace_grid

from region_engine import build_model, design_from_dict
from region_engine.mechanisms.five_bar import PAPER_DESIGN
from region_engine.studies import (
    INDEX_COLUMNS,
    RowWriter,
    SpecError,
    StudySpec,
    design_indices,
    local_client,
    point_key,
    read_rows,
    run_study,
)

ROOT = Path(__file__).resolve().parent.parent
PAPER = {k: (list(v) if isinstance(v, tuple) else v) for k, v in PAPER_DESIGN.items()}
GRID = {  # 3 x 3, one invalid distal length (3 error rows), the paper's design at (5, 5), 7
    "base": PAPER,
    "vary": {"distal": {"values": [[4, 4], [5, 5], [-1, 5]]}, "bases[1][0]": {"values": [5, 7, 9]}},
    "depth": 6,
}


def _key_rows(spec: StudySpec, rows: list[dict]) -> dict[str, dict]:
    keyed = {point_key(r, spec.paths): r for r in rows}
    assert len(keyed) == len(rows), "a design has two rows"
    return keyed


def _same_indices(spec: StudySpec, a: list[dict], b: list[dict]) -> None:
    """Exactly the same designs with exactly the same index columns (times differ)."""
    ka, kb = _key_rows(spec, a), _key_rows(spec, b)
    assert set(ka) == set(kb) == {point_key(p, spec.paths) for p in spec.points()}
    cols = ("status", "error", *INDEX_COLUMNS, "cells_evaluated")
    for k in ka:
        assert {c: ka[k][c] for c in cols} == {c: kb[k][c] for c in cols}, k


@pytest.fixture(scope="module")
def client():
    with local_client(2) as c:
        yield c


@pytest.fixture(scope="module")
def grid_spec() -> StudySpec:
    return StudySpec.from_dict(GRID)


@pytest.fixture(scope="module")
def serial_rows(grid_spec):
    return run_study(grid_spec)


# ---------------------------------------------------------------- the spec
def test_issue_spec_shape_grid_and_paths() -> None:
    spec = StudySpec.from_dict(
        {
            "base": PAPER,
            "vary": {
                "distal": {"values": [[4, 4], [5, 5], [6, 6]]},
                "bases[1][0]": {"values": [5, 7]},
                "proximal[0]": {"from": 6, "to": 9, "steps": 4},
            },
            "depth": 10,
        }
    )
    assert spec.depth == 10 and spec.paths == ("distal", "bases[1][0]", "proximal[0]")
    points = spec.points()
    assert len(points) == spec.size == 24
    assert points[0] == {"distal": [4.0, 4.0], "bases[1][0]": 5.0, "proximal[0]": 6.0}
    assert [p["proximal[0]"] for p in points[:4]] == [6.0, 7.0, 8.0, 9.0]  # last parameter fastest
    assert len({point_key(p, spec.paths) for p in points}) == 24
    d = spec.design(points[-1])
    assert d["distal"] == [6.0, 6.0] and d["bases"] == [[0.0, 0.0], [7.0, 0.0]] and d["proximal"] == [9.0, 8.0]
    assert PAPER["proximal"] == [8.0, 8.0]  # the base is not modified
    assert StudySpec.from_dict({"base": PAPER, "vary": {"distal": {"values": [[5, 5]]}}}).depth == 8


@pytest.mark.parametrize(
    ("vary", "field"),
    [
        ({"distl": {"values": [[5, 5]]}}, "vary.distl"),
        ({"bases[2][0]": {"values": [1]}}, "vary.bases[2][0]"),
        ({"bases[1": {"values": [1]}}, "vary.bases[1"),
        ({"bases[0]x": {"values": [1]}}, "vary.bases[0]x"),
        ({"proximal[0]": {"from": 6, "to": 9}}, "vary.proximal[0]"),
        ({"proximal[0]": {"from": 6, "to": 9, "steps": 0}}, "vary.proximal[0].steps"),
        ({"proximal[0]": {"values": []}}, "vary.proximal[0].values"),
        ({"proximal[0]": {"values": [1, 1.0]}}, "vary.proximal[0].values"),
        ({}, "vary"),
    ],
)
def test_spec_errors_name_the_field(vary: dict, field: str) -> None:
    with pytest.raises(SpecError) as exc:
        StudySpec.from_dict({"base": PAPER, "vary": vary})
    assert exc.value.field == field and exc.value.reason


def test_spec_errors_for_depth_and_samples() -> None:
    vary = {"distal": {"values": [[5, 5]]}}
    for extra, field in (({"depth": 0}, "depth"), ({"samples": -3}, "samples"), ({"bogus": 1}, "bogus")):
        with pytest.raises(SpecError) as exc:
            StudySpec.from_dict({"base": PAPER, "vary": vary, **extra})
        assert exc.value.field == field


def test_latin_hypercube_is_seeded_and_stratified() -> None:
    data = {
        "base": PAPER,
        "vary": {
            "bases[1][0]": {"from": 4, "to": 10, "steps": 2},
            "distal": {"from": [3, 3], "to": [7, 6], "steps": 2},
        },
        "samples": 20,
        "seed": 7,
    }
    spec = StudySpec.from_dict(data)
    pts = spec.points()
    assert len(pts) == 20 and pts == StudySpec.from_dict(data).points()
    assert pts != StudySpec.from_dict({**data, "seed": 8}).points()
    base = np.array([p["bases[1][0]"] for p in pts])
    assert sorted(np.floor((base - 4) / 6 * 20).astype(int)) == list(range(20))  # each stratum once
    distal = np.array([p["distal"] for p in pts])
    strata = np.floor((distal[:, 0] - 3) / 4 * 20).astype(int)
    assert sorted(strata) == list(range(20))
    assert np.allclose((distal[:, 1] - 3) / 3, (distal[:, 0] - 3) / 4)  # a list moves as one


@pytest.mark.slow
# ---------------------------------------------------------------- running
def test_dask_rows_equal_serial_rows(client, grid_spec, serial_rows) -> None:
    rows = run_study(grid_spec, client)
    _same_indices(grid_spec, rows, serial_rows)
    assert all(r["build_seconds"] > 0 for r in rows if r["status"] == "ok")
    assert len(client.scheduler_info()["workers"]) == 2


def test_invalid_design_is_an_error_row(serial_rows) -> None:
    errors = [r for r in serial_rows if r["status"] == "error"]
    assert len(errors) == 3 and {r["distal"][0] for r in errors} == {-1.0}
    assert all(r["error"].startswith("distal.0: ") for r in errors)
    assert all(r[c] is None for r in errors for c in INDEX_COLUMNS)
    assert all(r["status"] == "ok" and r["error"] is None for r in serial_rows if r["distal"][0] > 0)
    coincide = run_study(StudySpec.from_dict({"base": PAPER, "vary": {"bases[1][0]": {"values": [0, 7]}}, "depth": 6}))
    bad = next(r for r in coincide if r["bases[1][0]"] == 0.0)
    assert bad["status"] == "error" and "coincide" in bad["error"]


def test_study_row_is_the_engine_at_that_depth(serial_rows) -> None:
    row = next(r for r in serial_rows if r["distal"] == [5.0, 5.0] and r["bases[1][0]"] == 7.0)
    model = build_model(design_from_dict(PAPER), 6)
    assert (row["aspects"], row["n_regions"]) == (len(model.aspects), len(model.regions))
    assert row["cells_evaluated"] == model.stats["cells_evaluated"]


@pytest.mark.slow
def test_paper_design_in_a_study_matches_engine_and_reference(paper_model) -> None:
    """At the engine tests' depth: 9 aspects, 2 N-regions; the indices against an
    independent workspace grid (its own inverse kinematics): each N-region of the paper's
    design is one det A sign, so its projection is where some mode has that sign."""
    spec = StudySpec.from_dict({"base": PAPER, "vary": {"bases[1][0]": {"values": [7]}}, "depth": paper_model.depth})
    (row,) = run_study(spec)
    assert (row["aspects"], row["n_regions"]) == (len(paper_model.aspects), len(paper_model.regions)) == (9, 2)
    grid = workspace_grid(Design.of(PAPER), paper_model.box, 0.02)
    cell = grid["step"] ** 2
    maps = list(grid["sign"].values())
    total = np.any([m != 0 for m in maps], axis=0).sum() * cell
    by_sign = [np.any([m == s for m in maps], axis=0).sum() * cell for s in (1, -1)]
    largest_aspect = max(c["area"] for c in workspace_components(grid))
    assert row["workspace_area"] == pytest.approx(total, rel=0.005)
    assert row["n_connectivity"] == pytest.approx(max(by_sign) / total, rel=0.005)
    assert row["t_connectivity"] == pytest.approx(largest_aspect / total, rel=0.01)
    assert row["n_connectivity"] < 0.99  # not N-connected: neither N-region covers the workspace


def test_mirror_designs_have_the_same_indices() -> None:
    """Swapping the legs' distal lengths mirrors the design about x = 3.5 (the box and its
    cells too): every index must agree, whichever leg is which."""
    spec = StudySpec.from_dict({"base": PAPER, "vary": {"distal": {"values": [[3, 6], [6, 3]]}}, "depth": 6})
    a, b = run_study(spec)
    for c in INDEX_COLUMNS:
        assert a[c] == pytest.approx(b[c], rel=1e-9), c
    assert a["n_connectivity"] < 1.0 and a["t_connectivity"] < a["n_connectivity"]


def test_inner_measure_is_the_union_of_inside_cells() -> None:
    model = build_model(design_from_dict(PAPER), 7)
    inner, estimate = design_indices(model, "inner"), design_indices(model, "estimate")
    g = model.geometry  # shapely's union of the same cells, an independent union
    assert inner["workspace_area"] == pytest.approx(g.workspace.inner.area, rel=1e-9)
    assert inner["n_connectivity"] == pytest.approx(max(r.inner.area for r in g.regions) / g.workspace.inner.area)
    assert inner["workspace_area"] < estimate["workspace_area"] < g.workspace.outer.area


def test_union_volume_is_dimension_generic() -> None:
    """Two octrees over one box (two 'sheets' whose balls overlap): the dyadic union equals
    a brute-force count of the finest voxels painted by their inside leaves."""
    from types import SimpleNamespace

    from region_engine.paving.labels import INSIDE_POS, OUTSIDE
    from region_engine.paving.tree import build_tree
    from region_engine.studies.indices import union_volume

    def balls(centres: np.ndarray, r: float):
        def classify(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
            out = np.full(len(lo), OUTSIDE, dtype=np.int8)
            for c in centres:
                near, far = np.clip(c, lo, hi) - c, np.maximum(np.abs(lo - c), np.abs(hi - c))
                out = np.where(
                    (far**2).sum(1) < r * r, INSIDE_POS, np.where(((near**2).sum(1) <= r * r) & (out == 0), 3, out)
                )
            return out

        return classify

    lo, hi, depth = np.full(3, -1.0), np.full(3, 1.0), 5
    trees = (
        build_tree(balls(np.array([[-0.5, 0, 0], [0.5, 0, 0]]), 0.35), lo, hi, depth),
        build_tree(balls(np.array([[0.0, 0, 0]]), 0.45), lo, hi, depth),
    )
    members = [(s, np.flatnonzero(t.label == INSIDE_POS)) for s, t in enumerate(trees)]
    voxels = np.zeros((2**depth,) * 3, dtype=bool)
    for s, ids in members:
        for i in ids:
            span = 2 ** (depth - int(trees[s].level[i]))
            voxels[tuple(slice(int(x) * span, (int(x) + 1) * span) for x in trees[s].index[i])] = True
    expected = voxels.sum() * (2 / 2**depth) ** 3
    assert union_volume(SimpleNamespace(trees=trees), members) == pytest.approx(expected, rel=1e-12)
    separate = sum(t.volume(ids).sum() for (_, ids), t in zip(members, trees, strict=True))
    assert expected < separate  # they overlap: a sum would count the overlap twice


@pytest.mark.slow
def test_killed_worker_still_gives_every_row() -> None:
    spec = StudySpec.from_dict({"base": PAPER, "vary": {"proximal[0]": {"from": 6, "to": 9, "steps": 8}}, "depth": 7})
    rows: list[dict] = []
    first = threading.Event()
    with local_client(2) as c:
        pids = c.run(os.getpid)
        result: dict = {}

        def go() -> None:
            try:
                result["rows"] = run_study(spec, c, on_row=lambda r: (rows.append(r), first.set()))
            except Exception as exc:  # pragma: no cover - reported below
                result["error"] = exc

        t = threading.Thread(target=go)
        t.start()
        assert first.wait(60)
        busy = [w for w, keys in c.processing().items() if keys]
        assert busy, "no task in flight to kill"
        victim = pids[busy[0]]
        os.kill(victim, signal.SIGKILL)
        t.join(120)
        assert "error" not in result, result.get("error")
        after = set(c.run(os.getpid).values())
    assert victim not in after  # the process really died (its nanny started another)
    _same_indices(spec, result["rows"], run_study(spec))


# ---------------------------------------------------------------- the CLI
def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "app", "study", *args], capture_output=True, text=True, env=env,
                          timeout=180, **kw)  # fmt: skip


@pytest.mark.slow
def test_cli_local_cluster_parquet_progress_and_plot(tmp_path, grid_spec, serial_rows) -> None:
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(GRID))
    out, png = tmp_path / "results.parquet", tmp_path / "study.png"
    done = _cli(str(spec_file), "--out", str(out), "--workers", "2", "--plot", str(png))
    assert done.returncode == 0, done.stderr
    assert "dask: 2 workers, scheduler tcp://" in done.stderr  # its own LocalCluster of 2 processes
    assert "9/9 designs" in done.stderr and "[#" in done.stderr and "(3 error rows)" in done.stderr
    rows = read_rows(out)
    _same_indices(grid_spec, rows, serial_rows)
    assert list(rows[0])[:4] == ["distal", "bases[1][0]", "status", "error"]
    assert [r["distal"] for r in rows[:3]] == [[4.0, 4.0]] * 3  # written in study order
    assert not (tmp_path / "results.parquet.journal.jsonl").exists()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.slow
def test_cli_scheduler_address_and_csv(tmp_path, client, grid_spec, serial_rows) -> None:
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(GRID))
    out = tmp_path / "results.csv"
    done = _cli(str(spec_file), "--out", str(out), "--scheduler", client.scheduler.address, "--format", "csv")
    assert done.returncode == 0, done.stderr
    assert out.read_text().splitlines()[0].startswith("distal,bases[1][0],status,error,aspects,")
    _same_indices(grid_spec, read_rows(out), serial_rows)


def test_cli_bad_spec_names_the_field(tmp_path) -> None:
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps({**GRID, "vary": {"distal[5]": {"values": [1]}}}))
    done = _cli(str(spec_file), "--out", str(tmp_path / "r.parquet"), "--workers", "0")
    assert done.returncode != 0 and "invalid study: vary.distal[5]: " in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_cli_killed_then_resumed_loses_nothing(tmp_path, client, fmt: str = "parquet") -> None:
    data = {"base": PAPER, "vary": {"proximal[0]": {"from": 6, "to": 9, "steps": 12}}, "depth": 7}
    spec = StudySpec.from_dict(data)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(data))
    out = tmp_path / f"results.{fmt}"
    progress = out.with_name(out.name + ".journal.jsonl") if fmt == "parquet" else out
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "app", "study", str(spec_file), "--out", str(out), "--scheduler",
           client.scheduler.address]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:  # header line + at least 3 rows, then kill it
        if progress.exists() and len(progress.read_text().splitlines()) >= 4:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    before = read_rows(progress, "csv") if fmt == "csv" else _journal_rows(progress)
    assert 3 <= len(before) < spec.size, "the kill came too late to test anything"
    done = _cli(str(spec_file), "--out", str(out), "--scheduler", client.scheduler.address, "--resume")
    assert done.returncode == 0, done.stderr
    assert f"resuming: {len(before)} of {spec.size} designs" in done.stderr
    rows = read_rows(out)
    keyed = _key_rows(spec, rows)
    for r in before:  # kept, not computed again (a rebuild would take another time)
        assert keyed[point_key(r, spec.paths)]["build_seconds"] == r["build_seconds"]
    _same_indices(spec, rows, run_study(spec))


def test_resume_drops_a_torn_csv_line_and_refuses_another_study(tmp_path, grid_spec, serial_rows) -> None:
    out = tmp_path / "r.csv"
    with RowWriter(out, grid_spec, "csv") as w:
        for r in serial_rows[:4]:
            w.add(r)
    text = out.read_text()
    out.write_text(text + text.splitlines()[-1][:20])  # a killed run's half-written line
    w = RowWriter(out, grid_spec, "csv", resume=True)
    assert set(w.existing) == {point_key(r, grid_spec.paths) for r in serial_rows[:4]}
    left = run_study(grid_spec, skip=w.done, on_row=w.add)
    w.close()
    assert len(left) == 5
    _same_indices(grid_spec, read_rows(out), serial_rows)
    other = StudySpec.from_dict({**GRID, "depth": 7})
    with pytest.raises(SpecError, match="another study"):
        RowWriter(tmp_path / "p.parquet", grid_spec).close() or RowWriter(tmp_path / "p.parquet", other, resume=True)
    # a CSV of another study with the same columns (only the depth differs) is refused too
    with pytest.raises(SpecError, match="another study"):
        RowWriter(out, other, "csv", resume=True)
    (tmp_path / "r.csv.study").unlink()
    with pytest.raises(SpecError, match="cannot tell which study"):
        RowWriter(out, grid_spec, "csv", resume=True)


@pytest.mark.slow
def test_cache_only_when_asked(tmp_path, client) -> None:
    spec = StudySpec.from_dict({"base": PAPER, "vary": {"bases[1][0]": {"values": [6, 7]}}, "depth": 5})
    plain = run_study(spec, client)
    cache = tmp_path / "cache"
    first = run_study(spec, client, cache_dir=str(cache))
    files = sorted(p.name for p in cache.iterdir())
    assert len([p for p in cache.glob("model-*/meta.json")]) == 2  # one model per design
    again = run_study(spec, client, cache_dir=str(cache))  # now loaded from the cache
    _same_indices(spec, first, plain)
    _same_indices(spec, again, plain)
    assert sorted(p.name for p in cache.iterdir()) == files


def test_plots_line_heat_map_and_scatter(grid_spec, serial_rows) -> None:
    from region_engine.studies import plot_study

    line = StudySpec.from_dict({"base": PAPER, "vary": {"bases[1][0]": {"from": 5, "to": 9, "steps": 3}}, "depth": 5})
    sampled = StudySpec.from_dict({**GRID, "vary": {"bases[1][0]": {"from": 5, "to": 9, "steps": 2}}, "samples": 4})
    for spec, rows in ((grid_spec, serial_rows), (line, run_study(line)), (sampled, run_study(sampled))):
        png = plot_study(spec, rows, "t_connectivity")
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5_000
    with pytest.raises(ValueError, match="index must be one of"):
        plot_study(grid_spec, serial_rows, "volume")


def _journal_rows(path: Path) -> list[dict]:
    lines = path.read_text().splitlines()[1:]
    rows = []
    for line in lines:
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return rows
