from __future__ import annotations

import json

import numpy as np
import pytest

from region_engine import DesignError, design_from_dict, load_design, paper_design
from region_engine.mechanisms.five_bar import PAPER_DESIGN


def test_paper_design_is_the_papers():
    d = paper_design().describe()
    assert d["bases"] == [[0, 0], [7, 0]] and d["proximal"] == [8, 8] and d["distal"] == [5, 5]
    assert np.allclose(d["joint_limits"], [[0, np.pi], [0, np.pi]])


def test_design_file_round_trip(tmp_path):
    p = tmp_path / "d.json"
    p.write_text(json.dumps(PAPER_DESIGN))
    assert load_design(p).describe() == paper_design().describe()


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"proximal": [8, -1]}, "proximal", "greater than 0"),
        ({"distal": [5, 0]}, "distal", "greater than 0"),
        ({"joint_limits": [[1, 0], [0, 3]]}, "joint_limits", "empty limits"),
        ({"joint_limits": [[0, 7], [0, 3]]}, "joint_limits", "full turn"),
        ({"bases": [[0, 0]]}, "bases", ""),
        ({"bases": [[0, 0], [70, 0]]}, "design", "workspace is empty"),
        ({"kind": "hexapod"}, "kind", "unknown mechanism kind"),
        ({"colour": "red"}, "colour", "Extra inputs"),
        ({"proximal": [8, float("nan")]}, "proximal", "finite"),
    ],
)
def test_bad_designs_name_the_field(change, field, words):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**PAPER_DESIGN, **change})
    assert exc.value.field.startswith(field)
    assert words in exc.value.reason


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(DesignError, match="cannot read"):
        load_design(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    with pytest.raises(DesignError, match="not valid JSON"):
        load_design(bad)
