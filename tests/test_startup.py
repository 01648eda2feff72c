"""Start-up on an empty cache: the server answers at once while the default design's model is
built in a child process (/ready 503 with the build's progress and phase), then serves it; the
build's progress follows every phase of a build-and-save, not the trees only."""

from __future__ import annotations

import json
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
import reference3 as ref
from fastapi.testclient import TestClient
from server import free_port, start, stop

from app.main import create_app
from app.settings import Settings
from region_engine import design_from_dict, load_or_build, paper_design, save
from region_engine.persistence import model_dir
from region_engine.regions.build import PHASES, build_model
from region_engine.tasks.point_to_point import point_to_point

DEPTH = 6
PROBLEM = "application/problem+json"


def test_progress_follows_every_phase_in_order(tmp_path):
    """The callback sees each phase of a build-and-save once, in order, with a non-decreasing
    fraction that reaches 1 at the end of the save; a two-argument callback still works."""
    seen: list[tuple[float, int, str]] = []
    mech = design_from_dict(ref.INNOCENTI_3RPR)
    model, source, _ = load_or_build(mech, 5, tmp_path, progress=lambda f, c, p: seen.append((f, c, p)))
    assert source == "built"
    phases = [p for _, _, p in seen]
    assert [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p] == list(PHASES)
    fractions = [f for f, _, _ in seen]
    assert fractions == sorted(fractions) and fractions[0] < 0.05 and fractions[-1] == 1.0
    trees_end = max(f for f, _, p in seen if p == "trees")
    assert trees_end < 0.5  # in 3-D the trees are a fifth of the work: the rest is reported too
    assert seen[-1][1] == model.stats["cells_evaluated"]  # cells: the trees' evaluations, then constant
    two: list[float] = []
    build_model(mech, 4, progress=lambda f, c: two.append(f))  # alone: 1.0 at the end of its own phases
    assert two and two == sorted(two) and two[-1] == 1.0 and len(set(two)) > 3


def _points(model, n: int, seed: int) -> list[list[float]]:
    lo, hi = model.box
    return np.random.default_rng(seed).uniform(lo, hi, (n, 3)).tolist()


@pytest.mark.slow
def test_a_start_up_that_must_build_serves_at_once_with_progress(tmp_path):
    """Real uvicorn, empty cache, a small 3-DOF design: /health answers while the model builds,
    /ready is a 503 problem with Retry-After and a progress that rises through several values,
    the default routes are 503 with Retry-After; then ready, with the engine's answers. A
    restart on that cache loads the model before it listens (the first /ready is 200)."""
    design = tmp_path / "innocenti.json"
    design.write_text(json.dumps(ref.INNOCENTI_3RPR))
    env = {"FEASIBILITY_MANIPULATOR": str(design), "FEASIBILITY_RESOLUTION": str(DEPTH),
           "FEASIBILITY_CACHE_DIR": str(tmp_path / "cache"), "FEASIBILITY_WAIT_FOR_MODEL": "0"}  # fmt: skip
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = start(env, port)
    try:
        progress: list[float] = []
        phases: list[str] = []
        refused = 0
        deadline = time.monotonic() + 120
        with httpx.Client(base_url=base, timeout=5) as c:
            while time.monotonic() < deadline:
                assert proc.poll() is None, proc.stderr.read()
                try:
                    r = c.get("/ready")
                except httpx.TransportError:
                    time.sleep(0.02)
                    continue
                if r.status_code == 200:
                    break
                assert r.status_code == 503 and r.headers["content-type"] == PROBLEM, r.text
                body = r.json()
                assert body["status"] == 503 and body["state"] in ("queued", "building"), body
                assert int(r.headers["retry-after"]) > 0
                assert 0.0 <= body["progress"] <= 1.0
                progress.append(body["progress"])
                phases.append(body["phase"])
                if refused < 3:  # while building: the server answers, the default design's routes say wait
                    assert c.get("/health").status_code == 200
                    q = c.post("/feasible/point-to-point", json={"points": [[0.0, 0.0, 0.0]]})
                    assert q.status_code == 503 and "retry-after" in q.headers, q.text
                    assert q.json()["type"].endswith("/building")
                    listed = c.get("/manipulators").json()["manipulators"]
                    assert listed[0]["default"] and listed[0]["status"] in ("queued", "building")
                    refused += 1
                time.sleep(0.02)
            else:
                raise AssertionError("not ready in time")
            ready = r.json()
            assert ready["status"] == "ready" and ready["source"] == "built", ready
            assert refused > 0
            assert progress == sorted(progress), progress  # never goes back
            inner = {p for p in progress if 0.0 < p < 1.0}
            assert len(inner) >= 2, progress  # more than one value between 0 and 1: progress is shown
            assert {"trees"} < {p for p in phases if p} and "volumes" in phases, phases  # past the trees too
            model = build_model(design_from_dict(ref.INNOCENTI_3RPR), DEPTH)
            assert ready["aspects"] == len(model.aspects) and ready["regions"] == len(model.regions)
            for seed in range(3):
                pts = _points(model, 12, seed)
                got = c.post("/feasible/point-to-point", json={"points": pts})
                assert got.status_code == 200 and got.json() == point_to_point(model, pts)
            assert c.get("/manipulators").json()["manipulators"][0]["status"] == "ready"
    finally:
        assert stop(proc)
    # a restart finds the model in the cache: loaded (memory-mapped) before it listens
    port = free_port()
    proc = start(env, port)
    try:
        deadline = time.monotonic() + 60
        while True:  # the first answer the server gives at all
            assert proc.poll() is None and time.monotonic() < deadline, "restart did not listen"
            try:
                first = httpx.get(f"http://127.0.0.1:{port}/ready", timeout=5)
                break
            except httpx.TransportError:
                time.sleep(0.02)
        assert first.status_code == 200 and first.json()["source"] == "cache", first.text
    finally:
        assert stop(proc)


def test_sigterm_while_the_start_up_build_runs_stops_cleanly(tmp_path):
    """Stopped while its start-up build runs: uvicorn shuts down gracefully and the build
    process goes with it."""
    env = {"FEASIBILITY_CACHE_DIR": str(tmp_path / "cache"), "FEASIBILITY_RESOLUTION": "12",
           "FEASIBILITY_WAIT_FOR_MODEL": "0"}  # fmt: skip
    port = free_port()
    proc = start(env, port)
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None and time.monotonic() < deadline, "no /ready answer"
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/ready", timeout=5)
            except httpx.TransportError:
                time.sleep(0.02)
                continue
            if r.status_code == 503 and r.json()["state"] == "building":
                break
            time.sleep(0.02)
        tasks = Path(f"/proc/{proc.pid}/task").iterdir()
        children = [int(c) for t in tasks for c in (t / "children").read_text().split()]
        assert children  # the build process
    finally:
        assert stop(proc)
    time.sleep(0.5)
    assert not [c for c in children if Path(f"/proc/{c}").exists() and "zombie" not in _state(c)]


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].splitlines()[0]
    except (OSError, IndexError):
        return "zombie"


def test_a_corrupt_cache_is_rebuilt_by_the_start_up_build(tmp_path):
    """In process (TestClient), without waiting: a corrupt cached model is not loaded before
    serving; the start-up build replaces it, /ready is 200 with the warning, answers are right."""
    mech = paper_design()
    model = build_model(mech, 6)
    folder = save(model, tmp_path)
    label = folder / "s0_label.npy"
    label.write_bytes(label.read_bytes()[:-7])  # truncated
    app = create_app(Settings(cache_dir=tmp_path, resolution=6, wait_for_model=False))
    with TestClient(app) as c:
        first = c.get("/ready")
        assert first.status_code == 503 and first.json()["state"] in ("queued", "building"), first.text
        deadline = time.monotonic() + 60
        while (r := c.get("/ready")).status_code != 200:
            assert r.status_code == 503 and r.json()["state"] != "failed", r.text
            assert time.monotonic() < deadline, "not ready in time"
            time.sleep(0.05)
        ready = r.json()
        assert ready["source"] == "built" and any("rebuilding" in w for w in ready["warnings"]), ready
        assert (model_dir(tmp_path, mech, 6) / "meta.json").exists()
        pts = [[3.0, 6.0], [4.0, 5.0], [8.0, 3.0], [-2.0, 9.0]]
        assert c.post("/feasible/point-to-point", json={"points": pts}).json() == point_to_point(model, pts)
