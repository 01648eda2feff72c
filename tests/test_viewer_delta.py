"""The viewer for a Delta (issue 24) in real headless Chromium against a real uvicorn: the slider is
z (the pose's third axis), redrawing the horizontal slice the service gives for that z (?z=), and
the robot is drawn from above and from the side (xz) where the API's witness joints put it
(computed here from the issue's conventions: A_i = R e_i, E_i = A_i + a (cos theta_i e_i -
sin theta_i z), B_i = P + r e_i; the two views together give each joint point in 3-D, whose arm
and rod must have the design's lengths); Play animates the task's motion plan in both views."""

from __future__ import annotations

import json
import math

import httpx
import numpy as np
import pytest
import reference_delta as ref
import test_viewer
from server import serve, stop
from test_viewer import ARTIFACTS, open_page
from test_viewer_three_dof import MECH, drawn_regions, enter, play, points_of, same_regions, served_regions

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


def _side_view(pose, joints) -> tuple[np.ndarray, np.ndarray]:
    """(legs (3, 3, 2): A_i, E_i, B_i seen from the side, (x, z); platform (3, 2))."""
    e, _ = ref.frames(ref.DELTA)
    a, q = ref.DELTA["proximal"], np.asarray(joints, float)
    base = np.stack([ref.DELTA["base_radius"] * e[:, 0], np.zeros(3)], 1)
    elbow = base + a * np.stack([np.cos(q) * e[:, 0], -np.sin(q)], 1)
    plat = np.stack([pose[0] + ref.DELTA["platform_radius"] * e[:, 0], np.full(3, pose[2])], 1)
    return np.stack([base, elbow, plat], axis=1), plat


def _check_views(pose, joints, top_legs, top_plat, side_legs, side_plat) -> None:
    """Both views where the kinematics puts them; their points together are 3-D joint points with
    the design's arm and rod lengths and the platform centred on the pose."""
    want_top, want_top_plat = _top_view(pose, joints)
    want_side, want_side_plat = _side_view(pose, joints)
    assert len(top_legs) == len(side_legs) == 3
    for i in range(3):
        top, side = points_of(top_legs[i]), points_of(side_legs[i])
        assert np.allclose(top, want_top[i], atol=1e-9) and np.allclose(side, want_side[i], atol=1e-9)
        assert np.allclose(top[:, 0], side[:, 0], atol=1e-12)  # one x in both views
        a3, e3, b3 = (np.array([top[k, 0], top[k, 1], side[k, 1]]) for k in range(3))
        assert abs(np.linalg.norm(e3 - a3) - ref.DELTA["proximal"]) < 1e-6
        assert abs(np.linalg.norm(b3 - e3) - ref.DELTA["distal"]) < 1e-6
    assert np.allclose(points_of(top_plat), want_top_plat, atol=1e-9)
    assert np.allclose(points_of(side_plat), want_side_plat, atol=1e-9)
    assert np.allclose(points_of(side_plat).mean(axis=0), [pose[0], pose[2]], atol=1e-9)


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


SIDE = "(g) => [[...g.querySelectorAll('polyline.leg')].map((l) => l.getAttribute('points')), " \
       "g.querySelector('polygon.platform').getAttribute('points')]"


def test_side_view_and_play(browser, served):
    """The home configuration and a task's witnesses in the side view beside the top view; Play
    draws every frame of the plan in both, the slider's z and its level line following the pose."""
    base, m = served
    page, errors = open_page(browser, base)
    assert page.is_visible("#side") and page.is_visible("#canvas")
    top = page.eval_on_selector("#canvas g.home g.mech3", MECH)
    side = page.eval_on_selector("#side g.home g.mech3", SIDE)
    _check_views(top[0], m["home"]["joints"], top[1], top[2], *side)
    x, y, z = m["home"]["point"]
    poses = [[x, y, z], [x + 0.05, y - 0.03, z - 0.04], [x - 0.04, y + 0.02, z + 0.03]]
    page.click("#clear")
    enter(page, poses)
    page.click("#check")
    page.wait_for_function("/feasible|not accepted/.test(document.getElementById('result').textContent)")
    answer = httpx.post(base + "/feasible/point-to-point", json={"points": poses}).json()
    assert answer["feasible"] and page.inner_text("#result").startswith(f"feasible in {answer['region']}")
    marks = page.eval_on_selector_all("#side circle.task-point", "(cs) => cs.map((c) => [c.getAttribute('cx'), "
                                      "c.getAttribute('cy'), c.dataset.index])")  # fmt: skip
    assert [(float(x), float(zz), int(i)) for x, zz, i in marks] == [(p[0], p[2], i) for i, p in enumerate(poses)]
    tops = page.eval_on_selector_all("#canvas g.answer g.mech3", f"(gs) => gs.map({MECH})")
    sides = page.eval_on_selector_all("#side g.answer g.mech3", f"(gs) => gs.map({SIDE})")
    assert len(tops) == len(sides) == len(answer["witnesses"])
    for (pose, legs, plat), side, w in zip(tops, sides, answer["witnesses"], strict=True):
        assert pose == w["point"]
        _check_views(pose, w["joints"], legs, plat, *side)
    assert page.eval_on_selector_all("#side g.home g.mech3", "(gs) => gs.length") == 0  # the answer replaced it
    played = play(page)
    plan = httpx.post(base + "/feasible/point-to-point", json={"points": poses, "plan": {}}, timeout=60).json()["plan"]
    pts = plan["points"]
    index = [f["index"] for f in played]
    assert index[0] == 0 and index[-1] == len(pts) - 1 and index == sorted(set(index))
    for f in played:
        p = pts[f["index"]]
        assert f["pose"] == p["pose"] and f["joints"] == p["positions"] and f["phi"] == pytest.approx(p["pose"][2])
        _check_views(f["pose"], f["joints"], f["legs"], f["platform"], f["side"]["legs"], f["side"]["platform"])
    assert [f["task"] for f in played if f["task"] is not None] == [0, 1, 2]
    level = page.eval_on_selector("#side line.slice-level", "(l) => [l.getAttribute('y1'), l.getAttribute('y2')]")
    assert [float(v) for v in level] == [pytest.approx(poses[-1][2])] * 2  # the slider's z, in the side view
    assert page.eval_on_selector_all("#side g.current g.mech3", "(gs) => gs.length") == 0  # cleared at the end
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-delta.png"))
    assert errors == []
    page.close()
