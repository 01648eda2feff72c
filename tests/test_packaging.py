"""The Dockerfile and the CLI do what the README says (no Docker engine runs here)."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

from shapely.geometry import shape

from app.progress_bar import BuildProgress
from region_engine import load_design
from region_engine.persistence import model_dir

ROOT = Path(__file__).resolve().parent.parent


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
    return [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]


def test_readme_opens_with_the_two_set_up_commands():
    serve, tests = readme_commands()[:2]
    assert serve.startswith("pip install .") and "uvicorn app.main:app" in serve
    assert tests.startswith("pip install '.[test]'") and "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests in ci


def test_dockerfile_installs_and_serves_like_the_readme():
    docker = (ROOT / "Dockerfile").read_text()
    serve = readme_commands()[0]
    install = serve.split("&&")[0].strip()
    assert re.search(rf"^RUN {re.escape(install)}$", docker, re.M)
    assert re.search(r"^FROM python:3\.1\d-slim", docker, re.M)
    cmd = json.loads(re.search(r"^CMD (\[.*\])$", docker, re.M).group(1))
    assert cmd[:2] == ["uvicorn", "app.main:app"] and cmd[cmd.index("--host") + 1] == "0.0.0.0"
    assert cmd[cmd.index("--port") + 1] == "8000"
    users = re.findall(r"^USER (\S+)$", docker, re.M)
    assert users and users[-1] not in ("root", "0")
    assert docker.index("USER") < docker.index("RUN python -m app build") < docker.index("CMD")
    assert "/health" in re.search(r"HEALTHCHECK.*?\n(.*?)\n", docker, re.S).group(0) + docker


def run_cli(*args: str, env_cache: Path, resolution: int = 9) -> subprocess.CompletedProcess:
    env = {"FEASIBILITY_CACHE_DIR": str(env_cache), "FEASIBILITY_RESOLUTION": str(resolution), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


def test_cli_build_regions_check(tmp_path):
    r = run_cli("build", env_cache=tmp_path)
    assert r.returncode == 0 and "9 aspects, 2 N-regions" in r.stdout
    assert list(tmp_path.glob("model-*/meta.json"))
    out = tmp_path / "n.geojson"
    r = run_cli("regions", "--kind", "n-connected", "--out", str(out), env_cache=tmp_path)
    assert r.returncode == 0
    feats = json.loads(out.read_text())["features"]
    assert [f["id"] for f in feats] == ["N1", "N2"] and all(shape(f["geometry"]).is_valid for f in feats)
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"curve": {"type": "segment", "start": [3.5, 8], "end": [1, 10]}, "samples": 3}))
    r = run_cli("check", str(task), env_cache=tmp_path)
    assert r.returncode == 0 and json.loads(r.stdout)["feasible"] is True
    task.write_text(json.dumps({"points": [[3.5, 8], [1, 2, 3]]}))
    r = run_cli("check", str(task), env_cache=tmp_path)
    assert r.returncode != 0 and "points" in r.stderr


def percents(text: str) -> list[int]:
    return [int(m) for m in re.findall(r"build\s+(?:\[[# ]*\]\s+)?(\d+)%", text)]


def test_cli_build_shows_progress_and_caches_a_3dof_model(tmp_path):
    design = ROOT / "examples" / "innocenti-3rpr.json"
    r = run_cli("build", "--design", str(design), env_cache=tmp_path, resolution=5)
    assert r.returncode == 0 and r.stdout.startswith("built: ")
    shown = percents(r.stderr)  # stderr is a pipe here: a line per 10% crossed, not a live bar
    assert len(shown) >= 3 and len(r.stderr.splitlines()) <= 12, r.stderr
    assert shown == sorted(shown) and shown[-1] == 100 and max(shown[:-1]) < 100
    assert (model_dir(tmp_path, load_design(design), 5) / "meta.json").exists()
    r = run_cli("build", "--design", str(design), env_cache=tmp_path, resolution=5)
    assert r.returncode == 0 and r.stdout.startswith("cache: ") and percents(r.stderr) == []


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_live_on_a_terminal_and_never_going_back():
    out = Terminal()
    bar = BuildProgress(out, interval=0.0)
    assert bar.live
    for f in (0.0, 0.3, 0.2, 0.7, 1.0):  # a fraction that goes back is not shown going back
        bar(f, int(1000 * f))
    live = out.getvalue()
    assert "\n" not in live and live.count("\r") == 5
    assert percents(live) == [0, 30, 30, 70, 99]  # the callback's 1 is the trees; not done yet
    bar.finish()
    assert percents(out.getvalue())[-1] == 100 and out.getvalue().endswith("\n")
    quiet = io.StringIO()
    bar = BuildProgress(quiet)  # not a terminal: a line per step crossed
    assert not bar.live
    for k in range(1001):
        bar(k / 1000, k)
    bar.finish()
    assert percents(quiet.getvalue()) == [*range(0, 100, 10), 100]
    silent = io.StringIO()
    BuildProgress(silent).finish()  # loaded from the cache: no callback, nothing shown
    assert silent.getvalue() == ""
