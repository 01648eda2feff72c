from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
# In-process apps (TestClient) and the servers tests start answer with the default model at once:
# start-up builds before serving. tests/test_startup.py sets 0 to test the build-while-serving start.
os.environ.setdefault("FEASIBILITY_WAIT_FOR_MODEL", "1")
# Builds in child processes run at normal priority here: at the service's default (idle) a build
# on a machine kept busy by other jobs may take minutes, and the tests wait for builds.
os.environ.setdefault("FEASIBILITY_BUILD_PRIORITY", "normal")

from region_engine import build_model, design_from_dict, paper_design

SPLIT_DESIGN = {
    "kind": "five-bar",
    "bases": [[0, 0], [7, 0]],
    "proximal": [8, 8],
    "distal": [2, 2.5],
    "joint_limits": [[-3, 3], [-3, 3]],
}


@pytest.fixture(scope="session")
def paper_model():
    return build_model(paper_design())


@pytest.fixture(scope="session")
def split_model():
    return build_model(design_from_dict(SPLIT_DESIGN), depth=10)


@pytest.fixture(scope="session")
def wide_delta():
    """A Delta whose limits ([-1, 2.5]) leave transitions and boundaries in the workspace, depth 5."""
    import reference_delta

    return build_model(design_from_dict({**reference_delta.DELTA, "joint_limits": [[-1.0, 2.5]] * 3}), 5)
