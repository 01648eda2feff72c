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
        ({"colour": "red"}, "colour", "unknown field (known: kind, bases, proximal"),
        ({"proximal": [8, float("nan")]}, "proximal", "finite"),
    ],
)
def test_bad_designs_name_the_field(change, field, words):
    with pytest.raises(DesignError) as exc:
        design_from_dict({**PAPER_DESIGN, **change})
    assert exc.value.field.startswith(field)
    assert words in exc.value.reason


def test_a_misspelt_field_is_named_with_the_closest_known_one_and_every_error_listed():
    design = {k: v for k, v in PAPER_DESIGN.items() if k != "proximal"}
    with pytest.raises(DesignError) as exc:
        design_from_dict({**design, "proximl": [8, 8], "distal": [5, -5]})
    err = exc.value
    assert (err.field, err.reason) == ("proximl", "unknown field; did you mean 'proximal'?")
    fields = [f for f, _ in err.errors]
    assert fields[0] == "proximl" and "proximal" in fields and any(f.startswith("distal") for f in fields)
    assert "misspelt" in dict(err.errors)["proximal"]
    assert "proximl: unknown field" in str(err) and "distal" in str(err)  # a CLI shows them all


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(DesignError, match="cannot read"):
        load_design(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    with pytest.raises(DesignError, match="not valid JSON"):
        load_design(bad)


@pytest.mark.parametrize("kind", ["five-bar", "3-RPR", "3-RRR"])
def test_one_legs_reach_margin_is_its_column(kind):
    """reach_margin(points, leg) (the transitions' bisection asks for one leg) is the leg's
    column of reach_margin(points), bit for bit, and is > 0 exactly where the leg reaches
    strictly by the distance from its base."""
    import reference3 as ref3

    design = {"five-bar": PAPER_DESIGN, "3-RPR": ref3.INNOCENTI_3RPR, "3-RRR": ref3.RRR_LIMITED}[kind]
    mech = design_from_dict(design)
    lo, hi = (np.asarray(b, dtype=float) for b in mech.workspace_box())
    points = lo + np.random.default_rng(1).random((20_000, len(lo))) * (hi - lo)
    full = mech.reach_margin(points)
    for leg in range(full.shape[1]):
        one = mech.reach_margin(points, leg)
        assert one.shape == (len(points), 1) and np.array_equal(one[:, 0], full[:, leg])
    if kind == "3-RRR":  # reaches iff |a - b| < |B_i - A_i| < a + b, B_i from the pose by hand
        c, s = np.cos(points[:, 2]), np.sin(points[:, 2])
        for leg in range(3):
            px, py = np.asarray(design["platform"][leg])
            bx = points[:, 0] + c * px - s * py - design["bases"][leg][0]
            by = points[:, 1] + s * px + c * py - design["bases"][leg][1]
            r = np.hypot(bx, by)
            a, b = design["proximal"][leg], design["distal"][leg]
            reach = (r > abs(a - b) + 1e-9) & (r < a + b - 1e-9)
            far = (np.abs(r - (a + b)) > 1e-9) & (np.abs(r - abs(a - b)) > 1e-9)
            assert np.array_equal((full[:, leg] > 0)[far], reach[far])
