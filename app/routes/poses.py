"""Pose-length checks at the HTTP edge: a pose must have as many coordinates as the design's
pose space (2 for the five-bar, 3 for a 3-DOF design: x, y, phi, or the Delta's x, y, z), named by
its JSON path (`points.0`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..problems import ProblemError

POSE_FIELDS = ("points", "control_points")
THIRD_AXES = ("phi", "z")  # a planar 3-DOF design's third coordinate, the Delta's


def _axes(dim: int, axes: Sequence[str] | None) -> tuple[str, ...]:
    return tuple(axes) if axes is not None else ("x", "y", "phi")[:dim]


def check_pose(pose: Any, dim: int, field: str, axes: Sequence[str] | None = None) -> None:
    if isinstance(pose, list) and len(pose) != dim:
        what = f"[{', '.join(_axes(dim, axes))}]"
        raise ProblemError(422, f"a pose of this design has {dim} coordinates {what}, got {len(pose)}", field)


def check_poses(poses: Any, dim: int, field: str, axes: Sequence[str] | None = None) -> None:
    if isinstance(poses, list):
        for i, pose in enumerate(poses):
            check_pose(pose, dim, f"{field}.{i}", axes)


def check_curve(spec: dict[str, Any], dim: int, axes: Sequence[str] | None = None) -> None:
    """Every pose of a curve spec, and a parametric curve's third coordinate (phi, or the Delta's
    z) only where the design has it."""
    names = _axes(dim, axes)
    for name in ("start", "end", "center"):
        if name in spec and not (name == "center" and dim != 2):
            check_pose(spec[name], dim, f"curve.{name}", names)
    for name in POSE_FIELDS:
        if name in spec:
            check_poses(spec[name], dim, f"curve.{name}", names)
    if spec.get("type") == "parametric":
        third = names[2] if dim == 3 else None
        for name in THIRD_AXES:
            if name != third and spec.get(name) is not None:
                if dim == 2:
                    raise ProblemError(422, f"{name}(t) only for a 3-DOF design (poses x, y, {name})", f"curve.{name}")
                raise ProblemError(422, f"{name}(t): not a coordinate of this design (poses {', '.join(names)})",
                                   f"curve.{name}")  # fmt: skip
        if third is not None and spec.get(third) is None:
            raise ProblemError(422, "required for a parametric curve of a 3-DOF design", f"curve.{third}")
