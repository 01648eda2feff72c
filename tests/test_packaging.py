"""The Dockerfile and the CLI do what the README says (no Docker engine runs here)."""

from __future__ import annotations

import io
import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from shapely.geometry import shape

from app.progress_bar import BuildProgress
from region_engine import DEFAULT_DEPTH, continuous, load, load_design, make_curve, paper_design
from region_engine.persistence import model_dir, model_key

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


def docker_stage(build_args: dict[str, str]) -> list[tuple[str, str, dict[str, str]]]:
    """The Dockerfile's instructions in order, each with the environment it runs in (ARG values,
    the build args overriding their defaults, and ENV; `${VAR}` substituted as Docker does)."""
    text = re.sub(r"\\\n", " ", (ROOT / "Dockerfile").read_text())
    env: dict[str, str] = {}
    steps = []
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        op, _, rest = line.strip().partition(" ")
        rest = re.sub(r"\$\{(\w+)\}", lambda m: env.get(m.group(1), ""), rest)
        if op in ("ARG", "ENV"):
            for item in shlex.split(rest):
                key, _, value = item.partition("=")
                env[key] = build_args.get(key, value) if op == "ARG" else value
        steps.append((op, rest, dict(env)))
    return steps


def baked_and_served(build_args: dict[str, str]) -> tuple[dict[str, str], dict[str, str], str]:
    """(FEASIBILITY_* when the model is built, FEASIBILITY_* the service starts with, design source)."""
    steps = docker_stage(build_args)
    feas = [{k: v for k, v in e.items() if k.startswith("FEASIBILITY_")} for _, _, e in steps]
    build = [i for i, (op, rest, _) in enumerate(steps) if op == "RUN" and rest == "python -m app build"]
    assert len(build) == 1
    copies = [shlex.split(rest) for op, rest, _ in steps if op == "COPY"]
    design = [c for c in copies if c[-1] == feas[build[0]].get("FEASIBILITY_MANIPULATOR")]
    assert len(design) == 1 and len(design[0]) == 3  # COPY --chown=... <the design> <FEASIBILITY_MANIPULATOR>
    return feas[build[0]], feas[-1], design[0][1]


def test_dockerfile_bakes_the_paper_design_by_default():
    baked, served, source = baked_and_served({})
    assert baked == served  # the service starts with the settings the model was built with
    assert served["FEASIBILITY_CACHE_DIR"].startswith("/home/app/")  # the non-root user's home
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert (ROOT / source).is_file() and source.split("/")[0] not in ignored  # in the build context
    # the default image's model is the one it baked before DESIGN existed: the paper's, at the default depth
    default = load_design(ROOT / source)
    assert model_key(default, int(served["FEASIBILITY_RESOLUTION"])) == model_key(paper_design(), DEFAULT_DEPTH)


@pytest.mark.slow
def test_dockerfile_bakes_any_design_and_start_up_only_loads_it(tmp_path):
    args = {"DESIGN": "examples/innocenti-3rpr.json", "RESOLUTION": "5"}
    baked, served, source = baked_and_served(args)
    assert source == args["DESIGN"] and baked == served
    assert served["FEASIBILITY_RESOLUTION"] == "5"
    # play the image's build step and its start-up here: the design copied where the ENV says,
    # `python -m app build` under the baked settings, then the serving settings find it cached
    image = tmp_path / "image"
    (image / served["FEASIBILITY_MANIPULATOR"].lstrip("/")).parent.mkdir(parents=True)
    shutil.copy(ROOT / source, image / served["FEASIBILITY_MANIPULATOR"].lstrip("/"))

    def run(env: dict[str, str]) -> subprocess.CompletedProcess:
        local = {k: str(image / v.lstrip("/")) if v.startswith("/") else v for k, v in env.items()}
        return subprocess.run([sys.executable, "-m", "app", "build"], cwd=ROOT, capture_output=True, text=True,
                              env={**local, "PATH": "/usr/bin:/bin"}, timeout=300)  # fmt: skip

    r = run(baked)
    assert r.returncode == 0 and r.stdout.startswith("built: ") and "100%" in r.stderr
    mech = load_design(ROOT / source)
    assert (model_dir(image / served["FEASIBILITY_CACHE_DIR"].lstrip("/"), mech, 5) / "meta.json").exists()
    r = run(served)
    assert r.returncode == 0 and r.stdout.startswith("cache: ")


def test_example_designs_are_the_readmes():
    blocks = [json.loads(b) for b in re.findall(r"```json\n(.*?)```", (ROOT / "README.md").read_text(), re.S)]
    for name in ("innocenti-3rpr.json", "3rrr.json"):
        assert json.loads((ROOT / "examples" / name).read_text()) in blocks, name
    assert load_design(ROOT / "examples" / "paper-five-bar.json").describe() == paper_design().describe()


def run_cli(
    *args: str, env_cache: Path, resolution: int = 9, design: Path | None = None
) -> subprocess.CompletedProcess:
    env = {"FEASIBILITY_CACHE_DIR": str(env_cache), "FEASIBILITY_RESOLUTION": str(resolution), "PATH": "/usr/bin:/bin"}
    if design is not None:
        env["FEASIBILITY_MANIPULATOR"] = str(design)
    return subprocess.run([sys.executable, "-m", "app", *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


@pytest.mark.slow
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


@pytest.mark.slow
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
    # check takes the design's poses (x, y, phi): the engine's answer for the same curve
    spec = {"type": "segment", "start": [10.0, 12.0, 0.3], "end": [12.0, 10.0, 0.5]}
    task = tmp_path / "task.json"
    task.write_text(json.dumps({"curve": spec, "samples": 3}))
    r = run_cli("check", str(task), env_cache=tmp_path, resolution=5, design=design)
    model = load(tmp_path, load_design(design), 5)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == json.loads(json.dumps(continuous(model, make_curve(spec, dim=3), samples=3)))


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
