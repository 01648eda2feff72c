"""Pose-length checks at the HTTP edge: a pose must have as many coordinates as the design's
pose space (2 for the five-bar, 3 for a 3-DOF design), named by its JSON path (`points.0`)."""

from __future__ import annotations

from typing import Any

from ..problems import ProblemError

POSE_FIELDS = ("points", "control_points")


def _what(dim: int) -> str:
    return "[x, y, phi]" if dim == 3 else "[x, y]"


def check_pose(pose: Any, dim: int, field: str) -> None:
    if isinstance(pose, list) and len(pose) != dim:
        raise ProblemError(422, f"a pose of this design has {dim} coordinates {_what(dim)}, got {len(pose)}", field)


def check_poses(poses: Any, dim: int, field: str) -> None:
    if isinstance(poses, list):
        for i, pose in enumerate(poses):
            check_pose(pose, dim, f"{field}.{i}")


def check_curve(spec: dict[str, Any], dim: int) -> None:
    """Every pose of a curve spec, and `phi` only for a 3-DOF design."""
    for name in ("start", "end", "center"):
        if name in spec and not (name == "center" and dim != 2):
            check_pose(spec[name], dim, f"curve.{name}")
    for name in POSE_FIELDS:
        if name in spec:
            check_poses(spec[name], dim, f"curve.{name}")
    if spec.get("type") == "parametric":
        if dim == 2 and spec.get("phi") is not None:
            raise ProblemError(422, "phi(t) only for a 3-DOF design (poses x, y, phi)", "curve.phi")
        if dim == 3 and spec.get("phi") is None:
            raise ProblemError(422, "required for a parametric curve of a 3-DOF design", "curve.phi")
