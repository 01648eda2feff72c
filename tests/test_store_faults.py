"""Faults of the store, recovered by themselves: a corrupt registered model is rebuilt, a full
cache disk neither loses the default design's model nor leaves files behind, a deleted design
leaves no lock file. Real files; the full disk is a 2 MB tmpfs (needs root to mount)."""

from __future__ import annotations

import contextlib
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import SPLIT_DESIGN
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from region_engine import build_model, design_from_dict, paper_design
from region_engine.persistence import model_dir
from region_engine.tasks.point_to_point import point_to_point

DESIGN = {**SPLIT_DESIGN, "resolution": 7}
POINTS = [[3.0, 6.0], [4.0, 5.0], [2.5, 7.5]]


def _wait(c: TestClient, mid: str, timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        entry = c.get(f"/manipulators/{mid}").json()
        if entry["status"] in ("ready", "failed"):
            return entry
        time.sleep(0.05)
    raise AssertionError(f"{mid} not built in time")


def _flip(path: Path, offset: int = 200) -> None:
    data = bytearray(path.read_bytes())
    data[offset : offset + 4] = bytes(b ^ 0xFF for b in data[offset : offset + 4])
    path.write_bytes(bytes(data))


@pytest.mark.slow
@pytest.mark.parametrize("first", ["query", "register again"])
def test_a_corrupt_registered_model_is_rebuilt(tmp_path, first):
    settings = Settings(cache_dir=tmp_path, resolution=6)
    with TestClient(create_app(settings)) as c:
        mid = c.post("/manipulators", json=DESIGN).json()["id"]
        assert _wait(c, mid)["status"] == "ready"
    folder = model_dir(tmp_path, design_from_dict(SPLIT_DESIGN), 7)
    _flip(folder / "s1_label.npy")
    expected = point_to_point(build_model(design_from_dict(SPLIT_DESIGN), 7), POINTS)
    with TestClient(create_app(settings)) as c:  # a restart on the corrupt store
        assert c.get(f"/manipulators/{mid}").json()["status"] == "ready"  # not known until it is read
        if first == "query":
            r = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": POINTS})
            assert r.status_code == 409 and r.json()["type"].endswith("/not-built") and "retry-after" in r.headers
            assert "checksum mismatch" in r.json()["detail"]
        else:
            r = c.post("/manipulators", json=DESIGN)
            assert r.status_code == 202 and r.json()["status"] in ("queued", "building"), r.text
        assert c.get(f"/manipulators/{mid}").json()["status"] in ("queued", "building")
        entry = _wait(c, mid)
        assert entry["status"] == "ready" and "checksum mismatch" in " ".join(entry["build"]["warnings"]), entry
        r = c.post(f"/manipulators/{mid}/feasible/point-to-point", json={"points": POINTS})
        assert r.status_code == 200 and r.json() == expected


@pytest.mark.slow
def test_a_deleted_design_leaves_no_lock_file(tmp_path):
    with TestClient(create_app(Settings(cache_dir=tmp_path, resolution=6))) as c:
        mid = c.post("/manipulators", json=DESIGN).json()["id"]
        assert _wait(c, mid)["status"] == "ready"
        lock = model_dir(tmp_path, design_from_dict(SPLIT_DESIGN), 7).with_suffix(".lock")
        assert lock.exists() and c.get(f"/manipulators/{mid}").status_code == 200  # asking leaves it as it is
        assert c.delete(f"/manipulators/{mid}").status_code == 204
        assert not lock.exists() and not lock.with_suffix("").exists()
        assert sorted(p.name for p in (tmp_path / "designs").iterdir()) == []


@contextlib.contextmanager
def _tmpfs(path: Path, size: str) -> Iterator[Path]:
    path.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                      capture_output=True).returncode:  # fmt: skip
        pytest.skip("mounting a tmpfs needs root")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


@pytest.mark.slow
def test_a_default_model_too_big_for_the_cache_is_served_from_memory(tmp_path):
    with _tmpfs(tmp_path / "small", "2m") as cache:
        settings = Settings(cache_dir=cache, resolution=10, wait_for_model=False)
        with TestClient(create_app(settings)) as c:
            deadline = time.monotonic() + 300
            while (r := c.get("/ready")).status_code != 200:
                assert r.json()["state"] != "failed", r.text
                assert time.monotonic() < deadline, "never ready"
                time.sleep(0.1)
            ready = r.json()
            assert any("kept in memory only" in w and "served from memory" in w for w in ready["warnings"]), ready
            got = c.post("/feasible/point-to-point", json={"points": POINTS})
            assert got.status_code == 200 and got.json() == point_to_point(build_model(paper_design(), 10), POINTS)
            assert c.get("/regions").status_code == 200


def test_a_registration_on_a_full_disk_is_507_and_leaves_nothing(tmp_path):
    with _tmpfs(tmp_path / "full", "1m") as cache:
        settings = Settings(cache_dir=cache, resolution=6, wait_for_model=True)
        with TestClient(create_app(settings)) as c:  # the default model's 0.4 MB fits; then the disk is filled
            filler = cache / "filler"
            with contextlib.suppress(OSError), filler.open("wb") as f:
                while True:
                    f.write(b"\0" * 65536)
                    f.flush()
            for _ in range(3):
                r = c.post("/manipulators", json=DESIGN)
                assert r.status_code == 507 and r.json()["type"].endswith("/insufficient-storage"), r.text
                assert "designs" in r.json()["detail"]
            left = [p.name for p in (cache / "designs").iterdir()] if (cache / "designs").exists() else []
            assert left == [] and [e["default"] for e in c.get("/manipulators").json()["manipulators"]] == [True]
            filler.unlink()  # room again: the same request registers
            r = c.post("/manipulators", json=DESIGN)
            assert r.status_code == 202 and _wait(c, r.json()["id"])["status"] == "ready"
