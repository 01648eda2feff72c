"""Load figures for the service, measured with wrk (a C load generator, not the bottleneck):

    python benchmarks/load.py [--seconds 3] [--connections 16] [--workers 2] [--rounds 3]
                               [--http h11 httptools] [--compare-http 4]

1. Start-up of one uvicorn worker: empty cache, then from cache.
2. Per request kind beside GET /health on the same server in the same run: requests/s at
   16 connections (`wrk -t1 -c16`, Lua scripts for POST bodies), the ratio to a /health run
   just before (median of the rounds), and p50/p99 latency at 4 connections (`wrk --latency -c4`).
3. Several workers sharing one model (gunicorn with uvicorn workers, `app/prefork.py`, and
   plain `uvicorn --workers` for comparison): each worker's start time and its memory from
   /proc/<pid>/smaps_rollup (RSS, PSS, USS = private pages: what an extra worker adds).

Only 127.0.0.1 is contacted. Needs /usr/bin/wrk (Debian package `wrk`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from server import free_port, start, stop, wait_ready  # noqa: E402

WRK = shutil.which("wrk") or "/usr/bin/wrk"
# the registered design of the table: a five-bar as deep as the default (resolution 11)
SECOND = {"kind": "five-bar", "bases": [[0, 0], [7, 0]], "proximal": [8, 8], "distal": [2, 2.5],
          "joint_limits": [[-3, 3], [-3, 3]], "resolution": 11}  # fmt: skip


def start_server(cache: str, http: str = "auto") -> tuple[subprocess.Popen, str, float]:
    port = free_port()
    t0 = time.perf_counter()
    proc = start({"FEASIBILITY_CACHE_DIR": cache}, port, http)
    base = f"http://127.0.0.1:{port}"
    wait_ready(proc, base, timeout=120)
    took = time.perf_counter() - t0
    deadline = time.monotonic() + 60  # measure the compiled path (it warms within about a second of /ready)
    while not httpx.get(f"{base}/ready").json().get("small_tasks_compiled", True) and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc, base, took


def scenarios(base: str, second: str) -> dict[str, tuple[str, str, dict | None, dict]]:
    rng = np.random.default_rng(0)
    ten = np.round(np.array([3.5, 8.0]) + rng.normal(0, 0.8, size=(10, 2)), 6).tolist()
    walk = np.round(np.cumsum(rng.normal(0, 0.02, size=(100, 2)), axis=0) + np.array([3.5, 8.0]), 6).tolist()
    gz = {"Accept-Encoding": "gzip"}
    return {
        "GET /health": ("GET", "/health", None, {}),
        "point-to-point, 10 points": ("POST", "/feasible/point-to-point", {"points": ten}, {}),
        "same, registered design (by id)": (
            "POST",
            f"/manipulators/{second}/feasible/point-to-point",
            {"points": ten},
            {},
        ),
        "continuous, 100-vertex polyline": (
            "POST",
            "/feasible/continuous",
            {"curve": {"type": "polyline", "points": walk}},
            {},
        ),
        "GET /regions (gzip)": ("GET", "/regions", None, gz),
    }


def lua(method: str, body: dict | None, headers: dict) -> str:
    lines = [f'wrk.method = "{method}"']
    if body is not None:
        lines += ['wrk.headers["Content-Type"] = "application/json"', f"wrk.body = {json.dumps(json.dumps(body))}"]
    lines += [f'wrk.headers["{k}"] = "{v}"' for k, v in headers.items()]
    return "\n".join(lines) + "\n"


def _ms(text: str) -> float:
    value, unit = re.fullmatch(r"([\d.]+)(us|ms|s)", text).groups()
    return float(value) * {"us": 1e-3, "ms": 1.0, "s": 1e3}[unit]


def wrk(url: str, script: str, connections: int, seconds: float) -> dict[str, float]:
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as f:
        f.write(script)
    try:
        cmd = [WRK, "-t1", f"-c{connections}", f"-d{max(1, round(seconds))}s", "--latency", "-s", f.name, url]
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 60).stdout
    finally:
        os.unlink(f.name)
    rate = float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))
    errors = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    lat = {p: _ms(v) for p, v in re.findall(r"^\s+(50|99)%\s+(\S+)$", out, re.M)}
    return {"rate": rate, "p50": lat.get("50", float("nan")), "p99": lat.get("99", float("nan")),
            "errors": int(errors.group(1)) if errors else 0}  # fmt: skip


def register(base: str) -> str:
    r = httpx.post(f"{base}/manipulators", json=SECOND, timeout=30)
    mid = r.json()["id"]
    while httpx.get(f"{base}/manipulators/{mid}").json()["status"] not in ("ready", "failed"):
        time.sleep(0.2)
    return mid


def _cpu(pid: int) -> float:
    """CPU seconds (user + system) the process has used."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def table(base: str, pid: int, second: str, seconds: float, connections: int, rounds: int, http: str) -> None:
    """Each row alternates with GET /health, `rounds` times: the ratio of each pair, then the
    median (on a shared machine the load of other processes changes between runs); the server's
    CPU time per request (from /proc, around the rate runs) is steadier than the rates."""
    print(f"\nwrk -t1 -c{connections} -d{max(1, round(seconds))}s (rate; {rounds} rounds, each beside a /health run, "
          f"median), wrk -t1 -c4 --latency (p50, p99); one uvicorn worker, --http {http}")  # fmt: skip
    print("load average before the table: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))
    print(f"{'request':34} {'req/s':>8} {'vs health':>9} {'us/req':>7} {'p50 ms':>7} {'p99 ms':>7}  ratios")
    health = lua("GET", None, {})

    def measured(url: str, script: str) -> dict[str, float]:
        c0 = _cpu(pid)
        out = wrk(url, script, connections, seconds)
        out["cpu"] = (_cpu(pid) - c0) / max(out["rate"] * max(1, round(seconds)), 1.0) * 1e6
        return out

    for name, (method, path, body, headers) in scenarios(base, second).items():
        script = lua(method, body, headers)
        rates, ratios, cpus, bad = [], [], [], 0
        for _ in range(rounds if path != "/health" else 0):
            h = wrk(base + "/health", health, connections, seconds)
            r = measured(base + path, script)
            rates.append(r["rate"])
            ratios.append(r["rate"] / h["rate"])
            cpus.append(r["cpu"])
            bad += r["errors"]
        if not rates:  # the /health row itself
            r = measured(base + path, script)
            rates, ratios, cpus = [r["rate"]], [1.0], [r["cpu"]]
        lat = wrk(base + path, script, 4, seconds)
        bad += lat["errors"]
        shown = " ".join(f"{x:.2f}" for x in ratios)
        print(f"{name:34} {np.median(rates):8.0f} {np.median(ratios):9.2f} {np.median(cpus):7.0f} {lat['p50']:7.2f} "
              f"{lat['p99']:7.2f}  {shown}" + (f"  {bad} non-2xx" if bad else ""))  # fmt: skip
    print("load average after the table: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))


def compare_http(cache: str, seconds: float, connections: int, rounds: int) -> None:
    """uvicorn with h11 and with httptools side by side, the runs interleaved (a shared machine's
    load drifts between tables): rate and server CPU per request of /health and the 10-point task."""
    servers = {}
    for http in ("h11", "httptools"):
        proc, base, _ = start_server(cache, http)
        servers[http] = (proc, base)
    ten = scenarios("", "0" * 16)["point-to-point, 10 points"][2]
    runs = {"GET /health": ("/health", lua("GET", None, {})),
            "point-to-point, 10 points": ("/feasible/point-to-point", lua("POST", ten, {}))}  # fmt: skip
    got: dict[tuple[str, str], list[tuple[float, float]]] = {}
    try:
        for _ in range(rounds):
            for http, (proc, base) in servers.items():
                for name, (path, script) in runs.items():
                    c0 = _cpu(proc.pid)
                    rate = wrk(base + path, script, connections, seconds)["rate"]
                    cpu = (_cpu(proc.pid) - c0) / max(rate * max(1, round(seconds)), 1.0) * 1e6
                    got.setdefault((http, name), []).append((rate, cpu))
    finally:
        for proc, _ in servers.values():
            stop(proc)
    print(f"\nh11 against httptools, {rounds} interleaved rounds of wrk -t1 -c{connections} (medians)")
    print(f"{'http':10} {'request':28} {'req/s':>7} {'us/req':>7}  ratio to /health per round")
    for http in servers:
        for name in runs:
            rows = got[(http, name)]
            ratios = [p[0] / h[0] for h, p in zip(got[(http, "GET /health")], rows, strict=True)]
            shown = " ".join(f"{x:.2f}" for x in ratios) if name != "GET /health" else ""
            print(f"{http:10} {name:28} {np.median([r for r, _ in rows]):7.0f} {np.median([c for _, c in rows]):7.0f}  "
                  f"{shown}")  # fmt: skip


# ---------------------------------------------------------------------------- several workers
def _boottime() -> float:
    return time.clock_gettime(time.CLOCK_BOOTTIME)


def _proc_start(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[19]) / os.sysconf("SC_CLK_TCK")  # starttime, seconds since boot


def _memory(pid: int) -> dict[str, int]:
    kb = {}
    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()[1:]:
        key, value = line.split(":")
        kb[key] = int(value.split()[0])
    return {"rss": kb["Rss"], "pss": kb["Pss"], "uss": kb["Private_Clean"] + kb["Private_Dirty"]}


def workers(cache: str, n: int, seconds: float, kind: str) -> None:
    port = free_port()
    env = {**os.environ, "FEASIBILITY_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    if kind == "gunicorn":
        cmd = [sys.executable, "-m", "gunicorn", "-c", "python:app.prefork", "app.main:app", "--workers", str(n),
               "--bind", f"127.0.0.1:{port}"]  # fmt: skip
    else:
        cmd = [sys.executable, "-m", "uvicorn", "app.main:app", "--workers", str(n), "--port", str(port),
               "--no-access-log"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ready: dict[int, float] = {}

    def read() -> None:
        for line in proc.stderr:
            m = re.search(r"\[(\d+)\] \[INFO\] Application startup complete", line)
            if m:
                ready[int(m.group(1))] = _boottime()
            elif "Application startup complete" in line:
                ready[len(ready)] = _boottime()  # uvicorn --workers does not name the worker

    threading.Thread(target=read, daemon=True).start()
    deadline = time.monotonic() + 120
    while len(ready) < n and time.monotonic() < deadline:
        time.sleep(0.05)
    kids = [int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
    kids = [k for k in kids if "resource_tracker" not in Path(f"/proc/{k}/cmdline").read_text()]
    base = f"http://127.0.0.1:{port}"
    ten = scenarios(base, "0" * 16)["point-to-point, 10 points"][2]
    pairs = []
    for _ in range(3):  # alternating, median ratio (this also touches every worker before measuring memory)
        h = wrk(base + "/health", lua("GET", None, {}), 16, seconds)
        pairs.append((wrk(base + "/feasible/point-to-point", lua("POST", ten, {}), 16, seconds)["rate"], h["rate"]))
    rate, health = {"rate": float(np.median([a for a, _ in pairs]))}, {"rate": float(np.median([b for _, b in pairs]))}
    ratio = float(np.median([a / b for a, b in pairs]))
    mem = {k: _memory(k) for k in kids}
    master = _memory(proc.pid)
    print(f"\n{kind}, {n} workers (cache warm): point-to-point {rate['rate']:.0f} req/s, /health {health['rate']:.0f}"
          f" req/s (median ratio {ratio:.2f})")  # fmt: skip
    print(f"  master: RSS {master['rss'] / 1024:.1f} MB, USS {master['uss'] / 1024:.1f} MB")
    first = None
    for i, k in enumerate(sorted(mem)):
        if kind == "gunicorn":
            boot = ready.get(k, float("nan")) - _proc_start(k)
        else:
            boot = sorted(ready.values())[i] - _proc_start(k) if len(ready) > i else float("nan")
        m = mem[k]
        first = first or m["rss"]
        print(f"  worker {i + 1}: start {boot:.2f} s, RSS {m['rss'] / 1024:.1f} MB, PSS {m['pss'] / 1024:.1f} MB,"
              f" USS {m['uss'] / 1024:.1f} MB = {m['uss'] / first:.0%} of worker 1's RSS")  # fmt: skip
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--connections", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--http", nargs="+", default=["auto"], choices=["auto", "h11", "httptools"],
                    help="uvicorn's HTTP implementation(s): one table each, in this order")  # fmt: skip
    ap.add_argument("--compare-http", type=int, default=0, metavar="ROUNDS",
                    help="then h11 and httptools side by side, this many interleaved rounds")  # fmt: skip
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        proc, base, cold = start_server(cache)
        while not list(Path(cache).glob("model-*/meta.json")):
            time.sleep(0.1)  # the cache is written in the background
        stop(proc)
        for http in args.http:
            proc, base, warm = start_server(cache, http)
            print(f"start-up to /ready (one uvicorn worker): {cold:.2f} s from scratch, {warm:.2f} s from cache")
            try:
                table(base, proc.pid, register(base), args.seconds, args.connections, args.rounds, http)
            finally:
                stop(proc)
        if args.compare_http:
            compare_http(cache, args.seconds, args.connections, args.compare_http)
        for kind in ("gunicorn", "uvicorn"):
            workers(cache, args.workers, min(args.seconds, 3), kind)


if __name__ == "__main__":
    main()
