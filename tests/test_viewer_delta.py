"""The viewer for a Delta (issue 24) in real headless Chromium against a real uvicorn: the slider is
z (the pose's third axis), redrawing the horizontal slice the service gives for that z (?z=), and
the robot is drawn from above where the API's witness joints put it (top view, computed here from
the issue's conventions: A_i = R e_i, E_i = A_i + a cos theta_i e_i, B_i = P + r e_i)."""

from __future__ import annotations

import json
import math

import httpx
import numpy as np
import pytest
import reference_delta as ref
import test_viewer
from server import serve, stop
from test_viewer import open_page
from test_viewer_three_dof import MECH, drawn_regions, points_of, same_regions, served_regions

browser = test_viewer.browser  # the viewer tests' module-scoped Chromium, shared


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    root = tmp_path_factory.mktemp("delta")
    (root / "design.json").write_text(json.dumps(ref.DELTA))
    env = {"FEASIBILITY_CACHE_DIR": str(root / "cache"), "FEASIBILITY_MANIPULATOR": str(root / "design.json"),
           "FEASIBILITY_RESOLUTION": "5"}  # fmt: skip
    proc, base = serve(env)
    yield base, httpx.get(base + "/manipulator").json()
    assert stop(proc)


def _top_view(pose, joints) -> tuple[np.ndarray, np.ndarray]:
    """(legs (3, 3, 2): A_i, E_i, B_i seen from above; platform (3, 2))."""
    e, _ = ref.frames(ref.DELTA)
    a = ref.DELTA["proximal"]
    base = ref.DELTA["base_radius"] * e[:, :2]
    elbow = base + a * np.cos(np.asarray(joints))[:, None] * e[:, :2]
    plat = np.asarray(pose)[:2] + ref.DELTA["platform_radius"] * e[:, :2]
    return np.stack([base, elbow, plat], axis=1), plat


def _slide(page, z: float) -> None:
    page.locator("#phi").fill(repr(z))
    page.wait_for_function(
        "(z) => Number(new URLSearchParams(document.body.dataset.regions.split('?')[1] || '').get('z')) === z", arg=z
    )


def test_z_slider_slices_and_the_robot_from_above(browser, served):
    base, m = served
    page, errors = open_page(browser, base)
    assert page.inner_text("#slider-name") == "z"
    assert page.is_checked("#projection")
    assert same_regions(drawn_regions(page), served_regions(base, projection="xy"))
    drawn = {}
    for z in (-0.5, 0.5):
        _slide(page, z)
        drawn[z] = drawn_regions(page)
        assert same_regions(drawn[z], served_regions(base, z=z))
        assert "rad" not in page.inner_text("#phi-value")
    assert not same_regions(drawn[-0.5], drawn[0.5])
    pose, legs, platform = page.eval_on_selector("g.home g.mech3", MECH)
    assert pose == m["home"]["point"]
    want_legs, want_plat = _top_view(pose, m["home"]["joints"])
    for got, want in zip(legs, want_legs, strict=True):
        assert np.allclose(points_of(got), want, atol=1e-9)
    assert np.allclose(points_of(platform), want_plat, atol=1e-9)
    assert math.isfinite(float(page.input_value("#phi")))
    assert errors == []
    page.close()
