"""Region geometry computed while the interpreter exits: a script that loads a model (its
geometry computed in a background thread) and ends must not die with "cannot schedule new
futures after interpreter shutdown"; the shapes are built in the thread itself instead."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import concurrent.futures.thread as cft, json
from region_engine import build_model, design_from_dict
from region_engine.mechanisms.five_bar import PAPER_DESIGN
mech = design_from_dict(PAPER_DESIGN)
areas = []
for shutting_down in (False, True):
    cft._shutdown = shutting_down  # what the interpreter's exit hook sets: submit() then raises
    geo = build_model(mech, 6).geometry
    areas.append([geo.workspace.get(b).area for b in ("inner", "estimate", "outer")]
                 + [a.get("estimate").area for a in geo.aspects])
print(json.dumps(areas))
"""


def test_geometry_is_computed_when_the_pool_takes_no_more_work():
    out = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    normal, at_exit = json.loads(out.stdout)
    assert normal == at_exit and len(normal) > 3 and normal[0] > 0
