"""Request and response bodies: the public contract (field names are the issues')."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, RootModel, create_model

from region_engine import DESIGNS
from region_engine import MAX_PLAN_LIMIT as MAX_LIMIT
from region_engine import MIN_PLAN_LIMIT as MIN_LIMIT

from .settings import MAX_RESOLUTION, MIN_RESOLUTION

MAX_COORDINATE = 1e6
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Angle = Annotated[float, Field(allow_inf_nan=False, ge=-1000.0, le=1000.0)]
Point = Annotated[
    list[Coordinate],
    Field(min_length=2, max_length=3, description="platform pose: [x, y] (five-bar), [x, y, phi] (planar 3-DOF design) "
          "or [x, y, z] (Delta)"),
]
Expression = Annotated[str, Field(min_length=1, max_length=1000, description="expression in t: + - * / ^ ( ) sin ...")]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class StartConfiguration(Strict):
    joints: list[Angle] = Field(min_length=2, max_length=3, description="actuated joints (rad), leg 1 first")


# a number, strictly (JSON true or "1" is no limit), within the engine's range
Rate = Annotated[float, Field(strict=True, ge=MIN_LIMIT, le=MAX_LIMIT, allow_inf_nan=False)]


class PlanRequest(Strict):
    """Ask for the answer's motion plan: a certified, timed joint trajectory (README: Motion plans)."""

    joint_velocity: list[Rate] | None = Field(
        None,
        min_length=2,
        max_length=3,
        description=f"|velocity| limit per actuated joint (rad/s, length/s), {MIN_LIMIT:g}..{MAX_LIMIT:g}; default 1; "
        "one per actuated joint (else 422 naming the field)",
    )
    joint_acceleration: list[Rate] | None = Field(
        None,
        min_length=2,
        max_length=3,
        description=f"|acceleration| limit per actuated joint (rad/s^2, length/s^2), {MIN_LIMIT:g}..{MAX_LIMIT:g}; "
        "default 2",
    )


class PointToPointRequest(Strict):
    points: list[Point] = Field(min_length=1, description="platform points, visited in order")
    start: StartConfiguration | None = Field(None, description="configuration the robot is in at the first point")
    plan: PlanRequest | None = Field(None, description="also answer with the motion plan (`plan` in the answer)")


class SegmentCurve(Strict):
    type: Literal["segment"]
    start: Point
    end: Point


class PolylineCurve(Strict):
    type: Literal["polyline"]
    points: list[Point] = Field(min_length=2)


class ArcCurve(Strict):
    type: Literal["arc"]
    center: Point
    radius: Coordinate = Field(gt=0)
    start_angle: Angle = Field(description="radians")
    end_angle: Angle = Field(description="radians")


class BezierCurve(Strict):
    type: Literal["bezier"]
    control_points: list[Point] = Field(min_length=2, max_length=31)


class ParametricCurve(Strict):
    type: Literal["parametric"]
    x: Expression
    y: Expression
    phi: Expression | None = Field(None, description="platform angle phi(t) (rad): for a planar 3-DOF design only")
    z: Expression | None = Field(None, description="platform height z(t): required for a Delta only")


Curve = Annotated[SegmentCurve | PolylineCurve | ArcCurve | BezierCurve | ParametricCurve, Field(discriminator="type")]


class ContinuousRequest(Strict):
    curve: Curve
    samples: int = Field(11, ge=2, le=1001, description="witness samples evenly spaced in t")
    plan: PlanRequest | None = Field(None, description="also answer with the motion plan along the curve")
    start: StartConfiguration | None = None


Sign = Literal["+", "-"]


class Configuration(BaseModel):
    point: list[float]
    joints: list[float]


class Witness(BaseModel):
    point: list[float]
    joints: list[float]
    working_mode: str = Field(description="branch sign per leg, leg 1 first, e.g. '+-'")
    det_a_sign: Sign
    aspect: str = Field(description="T-connected region id")
    certified: bool = Field(description="the point's cell proves the aspect (else: a local exact check did)")


class BranchChange(BaseModel):
    model_config = ConfigDict(populate_by_name=True)
    leg: int = Field(description="leg number, 1 = first base in the design")
    from_: Sign = Field(alias="from")
    to: Sign
    via: Configuration = Field(description="transition configuration on the leg's serial singularity")


class PairChanges(BaseModel):
    from_index: int
    to_index: int
    count: int
    changes: list[BranchChange]


class PointToPointDiagnostics(BaseModel):
    outside_workspace: list[int]
    regions_per_point: list[list[str]]
    unresolved_configurations: list[int] = Field(
        description="points with a configuration too close to a singularity to place"
    )
    longest_feasible_prefix: int | None = None
    reason: str | None = None
    plan_unavailable: str | None = Field(None, description="a plan was asked for, none was proven: why")


class PlanPoint(BaseModel):
    time_from_start: float = Field(description="seconds")
    pose: list[float] = Field(description="platform pose (a periodic phi unwrapped along the plan)")
    positions: list[float] = Field(description="actuated joints (angles unwrapped: equal modulo 2 pi to the IK's)")
    velocities: list[float]
    accelerations: list[float]
    working_mode: str
    det_a_sign: Sign
    task_point: int | None = Field(description="the task point this is (the answer's witness k), else null")


class Plan(BaseModel):
    """A ROS JointTrajectory's shape, plus what is ours: every segment between points proven valid,
    joints at most 0.01 apart, mode changes only at transition configurations, within the limits."""

    joint_names: list[str]
    duration: float
    points: list[PlanPoint]


class PointToPointResponse(BaseModel):
    feasible: bool
    region: str | None
    witnesses: list[Witness]
    branch_changes: list[PairChanges]
    total_branch_changes: int | None
    diagnostics: PointToPointDiagnostics
    plan: Plan | None = Field(None, description="with `plan` in the request: the motion plan (null: none)")


class SampleWitness(BaseModel):
    t: float
    point: list[float]
    joints: list[float] | None


class ModeReport(BaseModel):
    working_mode: str
    feasible: bool
    fails_at: float | None
    reason: (
        Literal[
            "unreachable",
            "serial-singularity",
            "parallel-singularity",
            "joint-limit",
            "obstacle",
            "link-collision",
            "passive-limit",
            "undefined",
        ]
        | None
    )
    leg: int | None
    obstacle: int | None = Field(None, description="reason obstacle: index of the obstacle in the design")
    link: str | None = Field(None, description="reason obstacle: the link that meets it, e.g. 'leg 1 distal'")
    links: list[str] | None = Field(None, description="reason link-collision: the two links that meet")
    passive: str | None = Field(None, description="reason passive-limit: the passive angle, e.g. 'angle at P'")
    proven: bool | None = Field(
        description="true: a violating point of the curve was found (the failure is certain); false: only not "
        "proven feasible within the budget and resolution; null when the mode is feasible"
    )


class Piece(BaseModel):
    t_start: float
    t_end: float
    aspect: str


class Reconfiguration(BaseModel):
    t: float
    point: list[float]
    from_aspect: str
    to_aspect: str
    possible: bool = Field(description="both aspects lie in one R_j")
    branch_changes: int | None


class ContinuousDiagnostics(BaseModel):
    uncovered_at: float | None
    reason: str | None = None
    plan_unavailable: str | None = Field(None, description="a plan was asked for, none was proven: why")
    proven: bool | None = Field(
        default=None,
        description="true: infeasibility is proven (every working mode has a proven failure, or the curve is "
        "undefined somewhere); false: not proven feasible; null when feasible",
    )


class ContinuousResponse(BaseModel):
    feasible: bool
    aspect: str | None
    region: str | None
    working_mode: str | None
    det_a_sign: Sign | None
    witnesses: list[SampleWitness]
    modes: list[ModeReport]
    pieces: list[Piece]
    reconfigurations: list[Reconfiguration]
    diagnostics: ContinuousDiagnostics
    plan: Plan | None = Field(None, description="with `plan` in the request: the motion plan along the curve")


class Problem(BaseModel):
    """RFC 9457 problem details."""

    type: str
    title: str
    status: int
    detail: str
    field: str | None = None
    errors: list[dict[str, str]] | None = None


class Health(BaseModel):
    status: Literal["ok"]


class Ready(BaseModel):
    status: Literal["ready"]
    source: Literal["cache", "built"]
    startup_seconds: float
    build_seconds: float | None
    cells_evaluated: int
    leaves: int
    aspects: int
    regions: int
    geometry_ready: bool = Field(description="region shapes computed (GET /regions waits for them otherwise)")
    small_tasks_compiled: bool = Field(
        description="the compiled few-point path is warm (lookup table built, kernels loaded: within about a second "
        "of start-up); until then small tasks take the vectorised path, with the same answers"
    )
    warnings: list[str]


class NotReady(Problem):
    """GET /ready before the default model is loaded: a problem document with the build's state."""

    state: Literal["queued", "building", "failed"] | None = Field(
        None, description="the default design's model: queued or building at start-up, or failed (with the reason)"
    )
    progress: float | None = Field(None, description="fraction of the build-and-save done, 0..1")
    phase: str | None = Field(
        None, description="the build's phase: trees, aspects, transitions, regions, volumes, geometry, save"
    )


class Feature(BaseModel):
    type: Literal["Feature"]
    id: str
    geometry: dict
    properties: dict


class FeatureCollection(BaseModel):
    type: Literal["FeatureCollection"]
    features: list[Feature]


class DesignStatus(BaseModel):
    """A design known to the service (POST /manipulators) and the state of its model."""

    id: str = Field(description="content hash of the normalised design and the resolution")
    default: bool = Field(description="the design the routes without /manipulators/{id} serve")
    design: dict = Field(description="the normalised design (as the mechanism describes itself)")
    resolution: int
    status: Literal["queued", "building", "ready", "failed"]
    progress: float | None = Field(description="fraction of the build done, 0..1, while queued or building")
    phase: str | None = Field(
        None, description="while building: trees, aspects, transitions, regions, volumes, geometry or save"
    )
    reason: str | None = Field(description="why the build failed")
    created: float = Field(description="registration time, seconds since the epoch")
    build: dict | None = Field(description="build figures: seconds, cells evaluated, leaves, aspects, regions")


class DesignList(BaseModel):
    manipulators: list[DesignStatus]


def _registration(kind: str, schema: type[BaseModel]) -> type[BaseModel]:
    """A design file of this kind plus the optional tree depth (documentation: the registry
    and the engine validate the body; a five-bar may leave `kind` out)."""
    fields: dict[str, Any] = {
        "resolution": (int | None, Field(None, ge=MIN_RESOLUTION, le=MAX_RESOLUTION[schema.pose_dim],
                                         description="tree depth (default FEASIBILITY_RESOLUTION)")),
    }  # fmt: skip
    if schema.model_fields["kind"].default != "five-bar":
        fields["kind"] = (Literal[kind], ...)  # only the five-bar is the kind of a design without one
    return create_model(f"{schema.__name__.removesuffix('Design')}Registration", __base__=schema, **fields)


class DesignRegistration(RootModel[Union[tuple(_registration(k, s) for k, s in DESIGNS.items())]]):  # noqa: UP007
    """POST /manipulators: a design file's JSON (as for FEASIBILITY_MANIPULATOR), of any kind, with
    an optional integer 'resolution' (tree depth; default FEASIBILITY_RESOLUTION)."""
