"""Design studies: many designs, one row of global indices each, serially or on Dask.

from region_engine.studies import StudySpec, run_study
spec = StudySpec.from_dict({"base": {...}, "vary": {"distal": {"values": [[4, 4], [5, 5]]}}})
rows = run_study(spec)                       # here, one design after the other
with local_client(2) as client:              # or any distributed.Client
    rows = run_study(spec, client)
"""

from .cluster import local_client, study_client
from .indices import AREAS, design_indices
from .output import FORMATS, RowWriter, read_rows
from .plot import plot_study
from .progress import Progress
from .run import INDEX_COLUMNS, ROW_COLUMNS, StudyIncomplete, evaluate_design, run_study
from .spec import DEFAULT_STUDY_DEPTH, SpecError, StudySpec, point_key

__all__ = [
    "AREAS",
    "DEFAULT_STUDY_DEPTH",
    "FORMATS",
    "INDEX_COLUMNS",
    "ROW_COLUMNS",
    "Progress",
    "RowWriter",
    "SpecError",
    "StudyIncomplete",
    "StudySpec",
    "design_indices",
    "evaluate_design",
    "local_client",
    "plot_study",
    "point_key",
    "read_rows",
    "run_study",
    "study_client",
]
