"""A real uvicorn process for tests: start on a free loopback port, wait, stop."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(env_extra: dict[str, str], port: int, http: str = "auto") -> subprocess.Popen:
    """uvicorn on 127.0.0.1:port; `http`: its HTTP implementation (auto: httptools if installed)."""
    env = {**os.environ, **env_extra}
    cmd = [
        sys.executable,
        "-m",
        "uvicorn",
        "app.main:app",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--no-access-log",
        "--http",
        http,
    ]
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_ready(proc: subprocess.Popen, base: str, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"server exited: {proc.stderr.read()}")
        try:
            r = httpx.get(f"{base}/ready", timeout=2)
            if r.status_code == 200:
                return r.json()
        except httpx.TransportError:
            pass
        time.sleep(0.05)
    raise AssertionError("server not ready in time")


def stop(proc: subprocess.Popen) -> bool:
    """SIGTERM; True when uvicorn shut down gracefully (it re-raises the signal afterwards,
    so the exit status is -SIGTERM or 0, and its log says it finished)."""
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode in (0, -signal.SIGTERM) and "Finished server process" in err


def serve(env_extra: dict[str, str], timeout: float = 120.0) -> tuple[subprocess.Popen, str]:
    """A started uvicorn on a free port, ready: (process, base URL)."""
    port = free_port()
    proc = start(env_extra, port)
    base = f"http://127.0.0.1:{port}"
    wait_ready(proc, base, timeout=timeout)
    return proc, base
