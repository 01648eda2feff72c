"""Mechanisms: the interface (`mechanism.py`), interval helpers, each mechanism's
kinematics and enclosures in its own module, and the design-file registry (`design.py`).

Adding a mechanism is one module here and one line in `design.DESIGNS`.
"""

from .design import DESIGNS, design_from_dict, load_design, paper_design
from .mechanism import CellEnclosure, IKResult, Mechanism, WorkingMode, mode_name, parse_mode, sign_name

__all__ = [
    "DESIGNS",
    "CellEnclosure",
    "IKResult",
    "Mechanism",
    "WorkingMode",
    "design_from_dict",
    "load_design",
    "mode_name",
    "paper_design",
    "parse_mode",
    "sign_name",
]
