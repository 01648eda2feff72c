"""Cells: the dimension-generic 2^n-tree, what an enclosure proves about a cell (labels),
and certified segments. Nothing here names a mechanism; it talks to the interface only.
"""

from .labels import BOUNDARY, INSIDE_NEG, INSIDE_POS, LABEL_NAMES, OUTSIDE, label_cells, label_sign
from .tree import CellTree, build_tree, connected_components

__all__ = [
    "BOUNDARY",
    "INSIDE_NEG",
    "INSIDE_POS",
    "LABEL_NAMES",
    "OUTSIDE",
    "CellTree",
    "build_tree",
    "connected_components",
    "label_cells",
    "label_sign",
]
