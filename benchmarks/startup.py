"""Start-up on an empty cache while the model is built in a child process (issues 11, 23):

    python benchmarks/startup.py [--depth3 8] [--depth2 11]
    python benchmarks/startup.py --designs innocenti rrr-folding rrr-folding-limited --depth3 8 --no-planar

For the paper's five-bar and the Innocenti 3-RPR: one uvicorn worker started on an empty
cache (FEASIBILITY_WAIT_FOR_MODEL=0): time to the first answer (/health), the /ready progress
seen (polled every 50 ms: distinct values and phases), time to ready; then a restart on that
cache: time to the first answer (the model is loaded before the server listens). `--phases` also
prints, per build phase as /ready reports it, the wall time from its first sight to the next
phase's and the CPU the server and its child processes (the build) used meanwhile (read from /proc at
each poll; Linux only), then the time from the build's end to /ready 200 (the server maps the
saved model and serves it). `--priority normal` runs the build at the server's priority
(FEASIBILITY_BUILD_PRIORITY; default idle: on a busy machine it waits for idle CPU).
Only 127.0.0.1 is contacted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from reference3 import DESIGNS3  # noqa: E402
from server import free_port, start, stop  # noqa: E402


def first_answer(proc, base: str, path: str) -> tuple[float, httpx.Response]:
    t0 = time.perf_counter()
    while True:
        if proc.poll() is not None:
            raise SystemExit(proc.stderr.read())
        try:
            return time.perf_counter() - t0, httpx.get(base + path, timeout=5)
        except httpx.TransportError:
            time.sleep(0.01)


TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def tree_cpu(pid: int, last: dict[int, float]) -> tuple[float, bool]:
    """(CPU seconds, user + system, of `pid` and its descendants, each the last value read while
    it lived (`last` keeps them: a finished build's figure stays); whether the busiest descendant,
    the build, has ended)."""
    todo, alive = [pid], set()
    while todo:
        p = todo.pop()
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            last[p] = (int(fields[11]) + int(fields[12])) / TICK
            alive.add(p)
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(k) for k in (task / "children").read_text().split()]
        except OSError:  # a process that just ended
            continue
    kids = {k: v for k, v in last.items() if k != pid}
    return sum(last.values()), bool(kids) and max(kids, key=kids.__getitem__) not in alive


def phase_table(seen: list[tuple[float, str, float]], ready: float, cpu_end: float) -> str:
    """Per stage (start-up: before the build's first phase; its phases; served: from the build
    process's end to /ready 200): wall from its first sight to the next one's, CPU of the server
    and its build child meanwhile."""
    firsts: list[tuple[str, float, float]] = []
    for t, stage, cpu in seen:
        if not firsts or firsts[-1][0] != stage:
            firsts.append((stage, t, cpu))
    rows = []
    for i, (stage, t, cpu) in enumerate(firsts):
        t1, c1 = (firsts[i + 1][1], firsts[i + 1][2]) if i + 1 < len(firsts) else (ready, cpu_end)
        rows.append(f"  {stage:<12} wall {t1 - t:6.2f} s  CPU {c1 - cpu:6.2f} s")
    return "\n".join(rows)


def run(name: str, design: dict | None, depth: int, phases: bool = False, priority: str | None = None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        env = {"FEASIBILITY_CACHE_DIR": f"{tmp}/cache", "FEASIBILITY_RESOLUTION": str(depth),
               "FEASIBILITY_WAIT_FOR_MODEL": "0"}  # fmt: skip
        if priority is not None:
            env["FEASIBILITY_BUILD_PRIORITY"] = priority
        if design is not None:
            (Path(tmp) / "design.json").write_text(json.dumps(design))
            env["FEASIBILITY_MANIPULATOR"] = f"{tmp}/design.json"
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        t0 = time.perf_counter()
        proc = start(env, port)
        try:
            listen, _ = first_answer(proc, base, "/health")
            seen: list[tuple[float, float, str | None]] = []
            cpu: dict[int, float] = {}
            stages: list[tuple[float, str, float]] = [(0.0, "start-up", 0.0)]
            built = False
            while True:
                r = httpx.get(base + "/ready", timeout=5)
                if r.status_code == 200:
                    break
                body = r.json()
                now = time.perf_counter() - t0
                seen.append((now, body["progress"], body["phase"]))
                if phases:
                    used, ended = tree_cpu(proc.pid, cpu)
                    built = built or ended
                    stages.append((now, "served" if built else body["phase"] or "start-up", used))
                time.sleep(0.05)
            ready = time.perf_counter() - t0
            cpu_end = tree_cpu(proc.pid, cpu)[0] if phases else 0.0
            server_cpu = cpu.get(proc.pid, 0.0)
            served = r.json()
        finally:
            stop(proc)
        port = free_port()
        proc = start(env, port)
        try:
            again, r = first_answer(proc, f"http://127.0.0.1:{port}", "/ready")
            assert r.status_code == 200 and r.json()["source"] == "cache", r.text
        finally:
            stop(proc)
    values = sorted({p for _, p, _ in seen})
    names = list(dict.fromkeys(p for _, _, p in seen if p))
    print(f"{name}, depth {depth}: first answer {listen:.2f} s, ready {ready:.2f} s; "
          f"{len(seen)} /ready 503s, {len(values)} distinct progress values "
          f"{[round(v, 3) for v in values]}, phases {names}; restart on the cache: first answer "
          f"(ready) {again:.2f} s")  # fmt: skip
    if phases:
        print(phase_table(stages, ready, cpu_end))
        print(f"  CPU (server and build) {cpu_end:.2f} s in all, the server's {server_cpu:.2f} s (its imports and "
              f"{len(seen)} /ready answers included); /ready: geometry_ready {served['geometry_ready']}, "
              f"aspects {served['aspects']}, regions {served['regions']}, leaves {served['leaves']}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depth2", type=int, default=11)
    ap.add_argument("--depth3", type=int, default=8)
    ap.add_argument("--designs", nargs="*", default=["innocenti"], choices=sorted(DESIGNS3), help="3-DOF designs")
    ap.add_argument("--no-planar", action="store_true", help="skip the paper's five-bar")
    ap.add_argument("--phases", action="store_true", help="wall and build CPU per build phase")
    ap.add_argument("--priority", choices=["idle", "low", "normal"], help="the build's CPU priority")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if not args.no_planar:
        run("five-bar (paper)", None, args.depth2, args.phases, args.priority)
    for name in args.designs:
        run(f"{DESIGNS3[name]['kind']} ({name})", DESIGNS3[name], args.depth3, args.phases, args.priority)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
