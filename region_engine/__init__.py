"""Region engine: N- and T-connected regions of parallel manipulators (Chablat & Wenger 1999).

A pure library, no web code: build (or load) a RegionModel once, then ask it questions.

    from region_engine import paper_design, build_model, locate
    model = build_model(paper_design())
    loc = locate(model, [[3.5, 8.0]])
"""

from .mechanisms.design import DesignError, design_from_dict, load_design, paper_design
from .mechanisms.mechanism import Mechanism, mode_name, parse_mode
from .persistence import CacheError, load, load_or_build, save
from .regions.build import DEFAULT_DEPTH, build_model, default_depth
from .regions.model import RegionModel
from .tasks.locate import Location, locate, region_of, resolution

__all__ = [
    "DEFAULT_DEPTH",
    "CacheError",
    "DesignError",
    "Location",
    "Mechanism",
    "RegionModel",
    "build_model",
    "default_depth",
    "design_from_dict",
    "load",
    "load_design",
    "load_or_build",
    "locate",
    "mode_name",
    "paper_design",
    "parse_mode",
    "region_of",
    "resolution",
    "save",
]
