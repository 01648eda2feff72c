"""Service settings from the environment (FEASIBILITY_*), and the depth bounds they are checked
against. A leaf: it imports nothing of the app."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from region_engine import Mechanism, default_depth

MAX_RESOLUTION = {2: 12, 3: 8}  # per workspace dimension: beyond it a 2^n-tree is too big to build here
MIN_RESOLUTION = 4


def max_resolution(mech: Mechanism) -> int:
    return MAX_RESOLUTION.get(mech.dim, 6)


def default_cache_dir() -> Path:
    return Path.home() / ".cache" / "trajectory-feasibility"


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="FEASIBILITY_", extra="ignore")

    manipulator: Path | None = Field(None, description="design JSON file; default: the paper's five-bar")
    resolution: int | None = Field(
        None,
        ge=4,
        le=13,
        description="tree depth: smallest cell = box / 2^resolution; default 11 for a planar (x, y) design, 8 for a "
        "3-DOF (x, y, phi) one",
    )
    cache_dir: Path | None = Field(default_factory=default_cache_dir, description="where built models are kept")
    max_points: int = Field(10_000, ge=1, le=100_000, description="most points (or vertices) in one request")
    request_seconds: float = Field(
        10.0,
        gt=0,
        le=600,
        description="time budget of one request's proofs: a continuous check's bisection and a motion plan's (past "
        "it, conservative answers: unproven stretches failed, plan null with the reason)",
    )
    # designs registered over HTTP (POST /manipulators)
    build_workers: int = Field(1, ge=1, le=16, description="builds running at once, each in its own process")
    build_queue: int = Field(8, ge=0, le=1000, description="builds waiting beyond the running ones (429 past it)")
    build_seconds: float = Field(300.0, gt=0, le=86_400, description="time budget of one build; past it, failed")
    build_priority: Literal["idle", "low", "normal"] = Field(
        "idle",
        description="CPU priority of build processes: idle (Linux SCHED_IDLE: only CPU nothing else wants, so "
        "queries never wait for a build, but on a machine kept busy a build can take very long), low (nice 19), "
        "normal (as the server)",
    )
    max_cells: int = Field(3_000_000, ge=1000, le=100_000_000, description="cells one build may evaluate")
    max_models: int = Field(
        4,
        ge=1,
        le=1000,
        description="models kept in memory, the default one included (never evicted; registered ones: least "
        "recently used evicted, reloaded from the cache on demand)",
    )
    wait_for_model: bool = Field(
        False,
        description="start-up waits for the default model before serving (as with no cache directory); "
        "default: a model not in the cache is built in a child process while the server answers /ready with 503 "
        "and its progress",
    )
    api_key: str | None = Field(None, min_length=8, description="Bearer key for POST/DELETE /manipulators")

    def depth(self, mech: Mechanism) -> int:
        """The default design's tree depth: FEASIBILITY_RESOLUTION, else the design's default."""
        return self.resolution if self.resolution is not None else default_depth(mech)


def load_settings() -> Settings:
    """Settings from the environment, the design file checked too; SystemExit with the
    offending variable or design field (never a traceback) when they are wrong."""
    from pydantic import ValidationError

    from region_engine import DesignError, load_design, paper_design

    try:
        settings = Settings()
    except ValidationError as exc:
        err = exc.errors()[0]
        raise SystemExit(f"invalid setting FEASIBILITY_{str(err['loc'][0]).upper()}: {err['msg']}") from None
    mech = paper_design()
    if settings.manipulator is not None:
        try:
            mech = load_design(settings.manipulator)
        except DesignError as exc:
            raise SystemExit(f"invalid design file {settings.manipulator}: {exc}") from None
    top = max_resolution(mech)
    if settings.depth(mech) > top:  # a 3-D tree at a planar depth would never finish
        raise SystemExit(f"invalid setting FEASIBILITY_RESOLUTION: at most {top} for a {mech.dim}-DOF design "
                         f"(the tree would have 2^({mech.dim} x {settings.resolution}) cells)")  # fmt: skip
    return settings
