"""The viewer for 3-DOF designs (issue 11) in real headless Chromium against a real uvicorn: the
phi slider redraws the slice the service gives for that phi (and the projection toggle its
projection); the legs and the platform triangle are drawn where the forward kinematics of the
API's witness joints put them (computed here with tests/reference3.py and by hand); Play animates
the task's motion plan (the same request with `plan`), drawing each frame from the plan's own pose
and joints, through the task's poses in order, the slider following each pose's phi."""

from __future__ import annotations

import itertools
import json
import math
import re
import time

import httpx
import numpy as np
import pytest
import reference3 as ref
import test_viewer
from server import serve, stop
from shapely.geometry import shape
from shapely.ops import unary_union
from test_viewer import ARTIFACTS, click_at, open_page

browser = test_viewer.browser  # the viewer tests' module-scoped Chromium, shared
DESIGNS = {"3-RPR": (ref.INNOCENTI_3RPR, 6), "3-RRR": (ref.RRR_LIMITED, 5)}  # (design, depth): builds in seconds
# a drawn mechanism (g.mech3) as [its pose, its legs' points, its platform's points]
MECH = (
    "(g) => [JSON.parse(g.dataset.pose), [...g.querySelectorAll('polyline.leg')].map((l) => l.getAttribute('points')), "
    "g.querySelector('polygon.platform').getAttribute('points')]"
)
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One model store for the module's servers: a design registered on one is loaded from the other's build."""
    return tmp_path_factory.mktemp("cache")


def _serve(kind: str, tmp_path_factory, cache):
    """(base URL, design dict, GET /manipulator) for a server whose default design is this one."""
    design, depth = DESIGNS[kind]
    root = tmp_path_factory.mktemp(kind)
    (root / "design.json").write_text(json.dumps(design))
    env = {"FEASIBILITY_CACHE_DIR": str(cache), "FEASIBILITY_MANIPULATOR": str(root / "design.json"),
           "FEASIBILITY_RESOLUTION": str(depth)}  # fmt: skip
    proc, base = serve(env)
    yield base, design, httpx.get(base + "/manipulator").json()
    assert stop(proc)


@pytest.fixture(scope="module")
def rpr(tmp_path_factory, cache):
    yield from _serve("3-RPR", tmp_path_factory, cache)


@pytest.fixture(scope="module")
def rrr(tmp_path_factory, cache):
    yield from _serve("3-RRR", tmp_path_factory, cache)


@pytest.fixture(params=["rpr", pytest.param("rrr", marks=pytest.mark.slow)])
def served(request):
    """Each design's server in turn (one server per design for the whole module)."""
    return request.getfixturevalue(request.param)


def numbers(text: str) -> np.ndarray:
    return np.array([float(t) for t in NUMBER.findall(text)])


def drawn_regions(page) -> dict[str, np.ndarray]:
    """Every region path the page drew: id -> the coordinates in its path data, in order."""
    paths = page.evaluate(
        "[...document.querySelectorAll('path.region')].map((p) => [p.dataset.id, p.getAttribute('d')])"
    )
    return {rid: numbers(d) for rid, d in paths}


def served_regions(base: str, **query) -> dict[str, np.ndarray]:
    """The same from GET /regions: each feature's ring coordinates, flattened."""
    feats = httpx.get(base + "/regions", params=query, timeout=60).json()["features"]
    out = {}
    for f in feats:
        g = f["geometry"]
        polys = [g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]
        out[f["id"]] = np.array([c for rings in polys for ring in rings for p in ring for c in p], float)
    return out


def same_regions(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(
        a[k].shape == b[k].shape and np.allclose(a[k], b[k], rtol=0, atol=1e-9) for k in a
    )


def wait_slice(page, phi: float) -> None:
    """Wait until the page has drawn the slice at this phi (its last regions URL asks for it)."""
    page.wait_for_function(
        "(phi) => new URLSearchParams(document.body.dataset.regions.split('?')[1] || '').get('phi') !== null && "
        "Number(new URLSearchParams(document.body.dataset.regions.split('?')[1]).get('phi')) === phi",
        arg=phi,
        timeout=30_000,
    )


def slide(page, phi: float) -> None:
    """Move the slider to phi (an input event, as a drag does) and wait for its slice to be drawn."""
    page.locator("#phi").fill(repr(phi))
    wait_slice(page, phi)


def points_of(attr: str) -> np.ndarray:
    return numbers(attr).reshape(-1, 2)


def check_drawing(design: dict, pose, joints, legs: list[str], platform: str) -> None:
    """The drawn legs and platform are the forward kinematics of the witness (pose, joints)."""
    a_pts = np.asarray(design["bases"], float)
    b_pts = ref.platform_points(design, np.asarray(pose)[None])[0]  # B_i = (x, y) + R(phi) c_i
    assert np.allclose(points_of(platform), b_pts, atol=1e-9)
    assert len(legs) == 3
    for i, leg in enumerate(legs):
        p = points_of(leg)
        if design["kind"] == "3-RPR":  # A_i to B_i, of the witness's length rho_i
            assert p.shape == (2, 2)
            assert np.allclose(p, [a_pts[i], b_pts[i]], atol=1e-9)
            assert abs(math.dist(p[0], p[1]) - joints[i]) < 1e-6
        else:  # A_i -> E_i = A_i + a_i (cos theta_i, sin theta_i) -> B_i
            a, b, th = design["proximal"][i], design["distal"][i], joints[i]
            assert p.shape == (3, 2)
            elbow = a_pts[i] + a * np.array([math.cos(th), math.sin(th)])
            assert np.allclose(p, [a_pts[i], elbow, b_pts[i]], atol=1e-9)
            assert abs(math.dist(p[0], p[1]) - a) < 1e-6 and abs(math.dist(p[1], p[2]) - b) < 1e-6


def wrapped(phi: float, manipulator: dict) -> float:
    lo, hi = manipulator["workspace_box"][0][2], manipulator["workspace_box"][1][2]
    if not manipulator["pose"]["periodic"][2] or lo <= phi < hi:
        return phi
    return lo + (phi - lo) % (hi - lo)


def enter(page, poses) -> None:
    for p in poses:
        page.fill("#pose-input", ", ".join(repr(c) for c in p))
        page.click("#add-pose")


def run(page, poses, polyline: bool = False) -> str:
    page.click("#clear")
    page.check(f"input[name=mode][value={'polyline' if polyline else 'points'}]")
    enter(page, poses)
    page.click("#check")
    page.wait_for_function("/feasible|not accepted/.test(document.getElementById('result').textContent)")
    return page.inner_text("#result")


def play(page) -> list[dict]:
    page.evaluate("window.viewer.state.playStep = 10")
    page.click("#play")
    page.wait_for_selector("body[data-playing=true]", timeout=60_000)  # after the plan is fetched
    page.wait_for_selector("body[data-playing=false]", timeout=60_000)
    return page.evaluate("window.viewer.state.played")


def check_played(design: dict, m: dict, played: list[dict], plan: dict) -> None:
    """The animation drew the plan: frames in time order from its first point to its last, each
    the plan point's own pose and joints, drawn where their forward kinematics puts them, the
    slider at the pose's phi."""
    pts = plan["points"]
    index = [f["index"] for f in played]
    assert index[0] == 0 and index[-1] == len(pts) - 1 and index == sorted(set(index))
    for f in played:
        p = pts[f["index"]]
        assert f["pose"] == p["pose"] and f["joints"] == p["positions"] and f["task"] == p["task_point"]
        assert f["phi"] == pytest.approx(wrapped(p["pose"][2], m), abs=1e-12)
        check_drawing(design, f["pose"], f["joints"], f["legs"], f["platform"])
    assert sum(1 for p in pts if p["task_point"] is not None) == sum(1 for f in played if f["task"] is not None)


def same_pose(a, b) -> bool:
    """Equal poses, phi modulo 2 pi (a plan's phi is unwrapped along it)."""
    return a[:2] == b[:2] and abs(math.remainder(a[2] - b[2], 2 * math.pi)) < 1e-12


def near_home(manipulator: dict) -> list[list[float]]:
    x, y, phi = manipulator["home"]["point"]
    lo, hi = manipulator["workspace_box"]
    u = max(hi[0] - lo[0], hi[1] - lo[1]) / 100
    return [[x, y, phi], [x + 4 * u, y - 3 * u, phi + 0.05], [x - 3 * u, y + 2 * u, phi + 0.1]]


def test_slider_redraws_the_slice_and_projection(browser, served):
    base, design, m = served
    page, errors = open_page(browser, base)
    assert page.is_visible("#orientation") and not page.is_visible("input[name=mode][value=arc]")
    slider = page.locator("#phi")
    lo, hi = m["workspace_box"][0][2], m["workspace_box"][1][2]
    assert float(slider.get_attribute("min")) == lo and float(slider.get_attribute("max")) == hi
    # on load: the service's default view (the projection), the mechanism at its home pose
    assert page.is_checked("#projection")
    assert same_regions(drawn_regions(page), served_regions(base, projection="xy"))
    home = page.eval_on_selector("g.home g.mech3", MECH)
    assert home[0] == m["home"]["point"]
    check_drawing(design, home[0], m["home"]["joints"], home[1], home[2])
    drawn = {}
    for phi in (0.3, -0.7):
        slide(page, phi)
        assert not page.is_checked("#projection")  # the slider asks for its slice
        drawn[phi] = drawn_regions(page)
        assert same_regions(drawn[phi], served_regions(base, phi=phi))
        assert f"{phi:.4f} rad ({math.degrees(phi):.2f} deg)" in page.inner_text("#phi-value")
    assert not same_regions(drawn[0.3], drawn[-0.7])  # the slice changed with phi
    # the layers' visibility survives a redraw
    t1 = page.locator("path.region[data-id=T1]")
    assert "hidden" in t1.get_attribute("class")
    page.check("#layers input[data-id=T1]")
    slide(page, 0.25)
    assert "hidden" not in page.locator("path.region[data-id=T1]").get_attribute("class")
    page.check("#projection")
    page.wait_for_function("document.body.dataset.regions.endsWith('?projection=xy')")
    assert same_regions(drawn_regions(page), served_regions(base, projection="xy"))
    # a click places a pose at the slider's phi
    slide(page, 0.5)
    x, y, _ = m["home"]["point"]
    click_at(page, x, y)
    placed = page.evaluate("window.viewer.state.task")[-1]
    (x0, y0, _), (x1, y1, _) = m["workspace_box"]
    assert len(placed) == 3 and placed[2] == 0.5 and math.dist(placed[:2], [x, y]) < max(x1 - x0, y1 - y0) / 200
    assert errors == []
    page.close()


def test_witnesses_drawn_and_animated_in_order(browser, served):
    base, design, m = served
    page, errors = open_page(browser, base)
    poses = near_home(m)
    slide(page, 0.0)
    text = run(page, poses)
    answer = httpx.post(base + "/feasible/point-to-point", json={"points": poses}).json()
    assert answer["feasible"] and text.startswith(f"feasible in {answer['region']}")
    ghosts = page.eval_on_selector_all("g.answer g.mech3", f"(gs) => gs.map({MECH})")
    assert [g[0] for g in ghosts] == [w["point"] for w in answer["witnesses"]]
    for (pose, legs, platform), w in zip(ghosts, answer["witnesses"], strict=True):
        check_drawing(design, pose, w["joints"], legs, platform)
    played = play(page)
    plan = httpx.post(base + "/feasible/point-to-point", json={"points": poses, "plan": {}}, timeout=60).json()["plan"]
    check_played(design, m, played, plan)
    at_tasks = [f for f in played if f["task"] is not None]
    assert all(same_pose(f["pose"], w["point"]) for f, w in zip(at_tasks, answer["witnesses"], strict=True))
    last = wrapped(poses[-1][2], m)
    wait_slice(page, last)  # and its slice drawn
    assert float(page.input_value("#phi")) == pytest.approx(last)
    assert same_regions(drawn_regions(page), served_regions(base, phi=last))
    # a continuous task: a segment (two poses), animated along the API's samples
    text = run(page, poses[:2], polyline=True)
    curve = {"type": "segment", "start": poses[0], "end": poses[1]}
    answer = httpx.post(base + "/feasible/continuous", json={"curve": curve, "samples": 41}).json()
    assert answer["feasible"] and text.startswith(f"feasible in aspect {answer['aspect']}")
    played = play(page)
    plan = httpx.post(base + "/feasible/continuous", json={"curve": curve, "samples": 41, "plan": {}},
                      timeout=60).json()["plan"]  # fmt: skip
    check_played(design, m, played, plan)
    assert played[0]["pose"] == poses[0] and played[-1]["pose"] == poses[1]  # along the segment
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"viewer-{design['kind']}.png"))
    assert errors == []
    page.close()


def branch_change_task(base: str) -> list[list[float]]:
    """Two poses of one N-region, each in an aspect of it the other is not in (from the served
    slices' inner polygons): a point-to-point task the API answers with branch changes."""
    for phi in (0.0, 0.5, -0.5, 1.0):
        feats = httpx.get(base + "/regions", params={"phi": phi, "bound": "inner"}).json()["features"]
        ts = {
            f["id"]: (shape(f["geometry"]), f["properties"]["region"])
            for f in feats
            if f["properties"]["kind"] == "t-connected"
        }

        def only(k, ts=ts):
            return ts[k][0].difference(unary_union([g for j, (g, r) in ts.items() if j != k and r == ts[k][1]]))

        for a, b in itertools.permutations(ts, 2):
            if ts[a][1] != ts[b][1] or only(a).area < 0.05 or only(b).area < 0.05:
                continue
            p, q = only(a).representative_point(), only(b).representative_point()
            poses = [[p.x, p.y, phi], [q.x, q.y, phi]]
            r = httpx.post(base + "/feasible/point-to-point", json={"points": poses}).json()
            if r["feasible"] and r["total_branch_changes"] >= 1:
                return poses
    raise AssertionError("no task with a branch change found")


@pytest.mark.slow
def test_branch_changes_animated_through_transitions(browser, rrr):
    """3-RRR (the 3-RPR has one working mode): Play goes through each transition configuration."""
    base, design, m = rrr
    poses = branch_change_task(base)
    page, errors = open_page(browser, base)
    text = run(page, poses)
    answer = httpx.post(base + "/feasible/point-to-point", json={"points": poses}).json()
    assert text.startswith(f"feasible in {answer['region']}: {answer['total_branch_changes']} branch change(s)")
    vias = [c["via"] for c in answer["branch_changes"][0]["changes"]]
    played = play(page)
    plan = httpx.post(base + "/feasible/point-to-point", json={"points": poses, "plan": {}}, timeout=60).json()["plan"]
    check_played(design, m, played, plan)
    at_vias = [f for f in played if f["via"]]  # each transition configuration twice: left, then entered
    assert len(at_vias) == 2 * len(vias)
    for (left, entered), via in zip(zip(at_vias[::2], at_vias[1::2], strict=True), vias, strict=True):
        assert same_pose(left["pose"], via["point"]) and left["pose"] == entered["pose"]
        assert left["joints"] == entered["joints"] == pytest.approx(via["joints"], abs=1e-12)
    assert [f["task"] for f in played if f["task"] is not None] == [0, 1]
    assert errors == []
    page.close()


def test_animation_across_the_phi_seam(browser, rpr):
    """3-RPR (phi periodic): a segment from phi = 3.0 to 3.3 crosses phi = pi; the slider wraps to
    -pi with the poses."""
    base, design, m = rpr
    phis = [3.0, 3.14, 3.3 - 2 * math.pi]
    slices = []
    for phi in phis:
        feats = httpx.get(base + "/regions", params={"phi": phi, "bound": "inner"}).json()["features"]
        slices.append(unary_union([shape(f["geometry"]) for f in feats if f["properties"]["kind"] == "t-connected"]))
    p = slices[0].intersection(slices[1]).intersection(slices[2]).representative_point()
    poses = [[p.x, p.y, 3.0], [p.x, p.y, 3.3]]
    page, errors = open_page(browser, base)
    slide(page, 3.0)  # a slice, not the projection: the slice follows the slider
    text = run(page, poses, polyline=True)
    curve = {"type": "segment", "start": poses[0], "end": poses[1]}
    answer = httpx.post(base + "/feasible/continuous", json={"curve": curve, "samples": 41}).json()
    assert answer["feasible"] and text.startswith(f"feasible in aspect {answer['aspect']}")
    played = play(page)
    plan = httpx.post(base + "/feasible/continuous", json={"curve": curve, "samples": 41, "plan": {}},
                      timeout=60).json()["plan"]  # fmt: skip
    check_played(design, m, played, plan)
    crossed = [f for f in played if f["pose"][2] > math.pi]
    assert crossed and all(-math.pi <= f["phi"] < -2.9 for f in crossed)  # the slider went round
    wait_slice(page, played[-1]["phi"])
    assert same_regions(drawn_regions(page), served_regions(base, phi=played[-1]["phi"]))
    assert errors == []
    page.close()


@pytest.mark.slow
def test_switching_between_registered_3dof_designs(browser, rpr, rrr):
    """On the 3-RPR's server, register the 3-RRR (its model is in the shared store, built by the
    other server) and switch the page to it: its slider, slices and legs; then back."""
    base, _, _ = rpr
    design, depth = DESIGNS["3-RRR"]
    r = httpx.post(base + "/manipulators", json={**design, "resolution": depth})
    assert r.status_code in (200, 202), r.text
    mid = r.json()["id"]
    for _ in range(600):
        entry = httpx.get(f"{base}/manipulators/{mid}").json()
        if entry["status"] not in ("queued", "building"):
            break
        time.sleep(0.1)
    assert entry["status"] == "ready", entry
    page, errors = open_page(browser, base)
    legs = "[...document.querySelectorAll('g.home polyline.leg')].map((l) => l.getAttribute('points'))"
    assert {len(points_of(leg)) for leg in page.evaluate(legs)} == {2}  # the 3-RPR: A_i to B_i
    page.select_option("#design-select", mid)
    page.wait_for_selector(f"body[data-design='{mid}']")
    m = httpx.get(f"{base}/manipulators/{mid}/manipulator").json()
    assert float(page.locator("#phi").get_attribute("max")) == m["workspace_box"][1][2] == 1.5
    slide(page, 0.3)
    assert page.evaluate("document.body.dataset.regions") == f"/manipulators/{mid}/regions?phi=0.3"
    assert same_regions(drawn_regions(page), served_regions(f"{base}/manipulators/{mid}", phi=0.3))
    home = page.eval_on_selector("g.home g.mech3", MECH)
    assert home[0] == m["home"]["point"]
    check_drawing(design, home[0], m["home"]["joints"], home[1], home[2])  # A_i -> E_i -> B_i
    page.select_option("#design-select", "")
    page.wait_for_selector("body[data-design='default']")
    assert {len(points_of(leg)) for leg in page.evaluate(legs)} == {2}
    slide(page, 2.5)  # the 3-RPR's periodic phi, outside the 3-RRR's limits
    assert same_regions(drawn_regions(page), served_regions(base, phi=2.5))
    assert errors == []
    page.close()


def apart_poses(base: str, m: dict) -> list[list[float]]:
    """Two poses, each in one N-region only (as the service places 400 random poses of the box):
    an infeasible task."""
    lo, hi = (np.asarray(c) for c in m["workspace_box"])
    poses = np.round(np.random.default_rng(1).uniform(lo, hi, size=(400, 3)), 6).tolist()
    regions = httpx.post(base + "/feasible/point-to-point", json={"points": poses}).json()["diagnostics"][
        "regions_per_point"]  # fmt: skip
    first: dict[str, list[float]] = {}
    for pose, r in zip(poses, regions, strict=True):
        if len(r) == 1:
            first.setdefault(r[0], pose)
    assert len(first) >= 2, first
    task = list(first.values())[:2]
    assert not httpx.post(base + "/feasible/point-to-point", json={"points": task}).json()["feasible"]
    return task


def test_first_use_sizes_view_and_an_infeasible_task(browser, served):
    """Issue 27: the header keeps one line at 1400 px; the view holds the platform at any pose of
    the box (not only the box and the bases); task poses are 12 px dots, numbered; an infeasible
    task draws each pose's configuration (the forward kinematics of its one-pose answer)."""
    base, design, m = served
    page, errors = open_page(browser, base)
    assert page.locator("header").bounding_box()["height"] < 45
    assert page.evaluate("document.getElementById('design').title").startswith("default, ")
    vx, vy, vw, vh = (float(v) for v in page.get_attribute("#canvas", "viewBox").split())
    (x0, y0, _), (x1, y1, _) = m["workspace_box"]
    reach = max(math.hypot(*c) for c in design["platform"])
    assert vx <= x0 - reach and vx + vw >= x1 + reach and -(vy + vh) <= y0 - reach and -vy >= y1 + reach
    canvas = page.locator("#canvas").bounding_box()
    for part in ("g.home polygon.platform", "g.home polyline.leg"):
        for b in page.locator(part).all():
            box = b.bounding_box()
            assert canvas["x"] <= box["x"] and box["x"] + box["width"] <= canvas["x"] + canvas["width"]
            assert canvas["y"] <= box["y"] and box["y"] + box["height"] <= canvas["y"] + canvas["height"]
    poses = apart_poses(base, m)
    text = run(page, poses)
    assert text.startswith("not feasible") and "point 1: configuration" in text
    for i in range(2):
        dot = page.locator(f"circle.task-point[data-index='{i}']").bounding_box()
        assert dot["width"] >= 11.5 and page.text_content(f"text.task-label[data-index='{i}']") == str(i)
    drawn = page.eval_on_selector_all("g.answer g.mech3", f"(gs) => gs.map({MECH})")
    assert [g[0] for g in drawn] == poses
    for (pose, legs, platform), p in zip(drawn, poses, strict=True):
        one = httpx.post(base + "/feasible/point-to-point", json={"points": [p]}).json()["witnesses"][0]
        check_drawing(design, pose, one["joints"], legs, platform)
    assert not page.locator("#play").is_disabled()
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"viewer-{design['kind']}-infeasible.png"))
    assert errors == []
    page.close()
