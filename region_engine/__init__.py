"""Region engine: N- and T-connected regions of parallel manipulators (Chablat & Wenger 1999).

A pure library, no web code: build (or load) a RegionModel once, then ask it questions.

    from region_engine import paper_design, build_model, locate
    model = build_model(paper_design())
    loc = locate(model, [[3.5, 8.0]])

The names below are the public API (the service imports the engine through them only,
tests/test_layout.py checks it).
"""

from .collector import paused as collector_paused
from .errors import QueryError
from .mechanisms.design import DESIGNS, DesignError, design_from_dict, load_design, paper_design
from .mechanisms.five_bar import PAPER_DESIGN
from .mechanisms.mechanism import Mechanism, angular_joints, mode_name, parse_mode, pose_axes
from .persistence import CacheError, is_building, load, load_or_build, model_dir, model_key, remove_lock, save
from .regions.build import DEFAULT_DEPTH, build_model, default_depth
from .regions.geometry3 import slice_geometry
from .regions.model import RegionModel
from .regions.pictures import model_slices, slice_orientations
from .tasks.continuous import continuous
from .tasks.curves import CURVE_TYPES, make_curve
from .tasks.locate import Location, locate, region_of, resolution
from .tasks.plan import MAX_LIMIT as MAX_PLAN_LIMIT
from .tasks.plan import MIN_LIMIT as MIN_PLAN_LIMIT
from .tasks.point_to_point import point_to_point
from .tasks.warm import warm, warmed

__all__ = [
    "CURVE_TYPES",
    "DEFAULT_DEPTH",
    "DESIGNS",
    "MAX_PLAN_LIMIT",
    "MIN_PLAN_LIMIT",
    "PAPER_DESIGN",
    "CacheError",
    "DesignError",
    "Location",
    "Mechanism",
    "QueryError",
    "RegionModel",
    "angular_joints",
    "build_model",
    "collector_paused",
    "continuous",
    "default_depth",
    "design_from_dict",
    "is_building",
    "load",
    "load_design",
    "load_or_build",
    "locate",
    "make_curve",
    "mode_name",
    "model_dir",
    "model_key",
    "model_slices",
    "paper_design",
    "parse_mode",
    "point_to_point",
    "pose_axes",
    "region_of",
    "remove_lock",
    "resolution",
    "save",
    "slice_geometry",
    "slice_orientations",
    "warm",
    "warmed",
]
