"""The viewer page in real headless Chromium (Debian's package, driven by Playwright)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import httpx
import numpy as np
import pytest
from server import ROOT, free_port, start, stop, wait_ready

from region_engine import locate

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]  # fmt: skip
ARTIFACTS = ROOT / "artifacts"

if not CHROMIUM and not os.environ.get("CI"):
    pytest.skip("no chromium here (CI installs Debian's package)", allow_module_level=True)
sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    port = free_port()
    proc = start({"FEASIBILITY_CACHE_DIR": str(tmp_path_factory.mktemp("cache"))}, port)
    url = f"http://127.0.0.1:{port}"
    wait_ready(proc, url)
    yield url
    assert stop(proc)


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        yield b
        b.close()


def only_in(model, region: int) -> np.ndarray:
    """A point whose configurations lie in this N-region only, far from any other."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(*model.box, size=(20_000, 2))
    loc = locate(model, pts)
    reg = np.where(loc.aspect >= 0, model.region_of[np.maximum(loc.aspect, 0)], -1)
    mine = ((reg == region) | (reg == -1)).all(axis=1) & (reg == region).any(axis=1) & loc.certified.any(axis=1)
    # keep points whose neighbourhood (the click rounds to 1e-3) is the same
    for p in pts[mine]:
        ring = p + 0.05 * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
        r2 = np.where(locate(model, ring).aspect >= 0, model.region_of[np.maximum(locate(model, ring).aspect, 0)], -1)
        if ((r2 == region) | (r2 == -1)).all() and (r2 == region).any(axis=1).all():
            return p
    raise AssertionError("no such point")


def open_page(browser, base):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(base + "/")
    page.wait_for_selector("body[data-ready=true]", timeout=60_000)
    return page, errors


def click_at(page, x: float, y: float) -> None:
    sx, sy = page.evaluate(f"window.viewer.toScreen({x}, {y})")
    page.mouse.click(sx, sy)


def check(page) -> str:
    page.click("#check")
    page.wait_for_function("/feasible|not accepted/.test(document.getElementById('result').textContent)")
    return page.inner_text("#result")


def test_page_draws_every_region(browser, base):
    page, errors = open_page(browser, base)
    features = httpx.get(base + "/regions").json()["features"]
    assert page.locator("path.region").count() == len(features) == 12
    assert page.locator("#layers li[data-id]").count() == len(features)
    assert page.locator("#layers li[data-overlap]").count() == 1  # where N1 (+) and N2 (-) overlap
    assert page.locator("g.home polyline.link").count() == 1  # the mechanism, drawn on load
    assert page.locator("rect.base").count() == 2
    # toggling a layer shows it
    t1 = page.locator("path.region[data-id=T1]")
    assert "hidden" in t1.get_attribute("class")
    page.check("#layers input[data-id=T1]")
    assert "hidden" not in t1.get_attribute("class")
    assert errors == []
    page.close()


def test_point_to_point_in_the_page(browser, base, paper_model):
    page, errors = open_page(browser, base)
    click_at(page, 3.5, 8.0)
    click_at(page, 1.0, 10.0)
    text = check(page)
    assert text.startswith("feasible in N")
    assert page.locator("g.answer polyline.link").count() >= 2  # the mechanism at each witness
    page.click("#play")
    page.wait_for_selector("g.current polyline.link", timeout=60_000)  # once the plan is fetched
    assert page.locator("g.current polyline.link").count() == 1
    page.click("#clear")
    a, b = only_in(paper_model, 0), only_in(paper_model, 1)
    click_at(page, *a)
    click_at(page, *b)
    text = check(page)
    assert text.startswith("not feasible") and "no single N-connected region" in text
    assert "point 0: in N1" in text and "point 1: in N2" in text
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-point-to-point.png"))
    assert errors == []
    page.close()


def test_continuous_in_the_page(browser, base):
    page, errors = open_page(browser, base)
    page.check("input[name=mode][value=polyline]")
    for x, y in [(3.5, 8.0), (8.0, 3.0)]:
        click_at(page, x, y)
    text = check(page)
    assert text.startswith("not feasible") and "fails at t =" in text and "pieces:" in text
    assert page.locator("circle.fail").count() >= 1
    page.check("input[name=mode][value=arc]")
    for x, y in [(3.5, 9.0), (5.5, 9.0), (1.5, 9.0)]:  # centre, start, end: a half circle
        click_at(page, x, y)
    text = check(page)
    assert "mode ++" in text
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-continuous.png"))
    assert errors == []
    page.close()


def test_regions_png_is_served(base, paper_model):
    from app.formats.render import size

    r = httpx.get(base + "/regions.png", timeout=60)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(r.content[16:20], "big"), int.from_bytes(r.content[20:24], "big")
    assert (width, height) == size(paper_model) == (1600, 1200)
    assert Path(ROOT / "docs" / "regions.png").exists()


def test_obstacles_drawn_and_a_drawn_circle_exported(browser, tmp_path_factory):
    """Free-aspects (issue 12): the design's obstacle is drawn; a circle drawn in the page is
    exported as the design with it added (the CLI step rebuilds from that file)."""
    import json

    from region_engine.mechanisms.five_bar import PAPER_DESIGN

    tmp = tmp_path_factory.mktemp("free")
    design = {**PAPER_DESIGN, "obstacles": [{"type": "circle", "center": [2.3, 9.5], "radius": 0.4}]}
    (tmp / "d.json").write_text(json.dumps(design))
    port = free_port()
    env = {"FEASIBILITY_CACHE_DIR": str(tmp / "cache"), "FEASIBILITY_MANIPULATOR": str(tmp / "d.json"),
           "FEASIBILITY_RESOLUTION": "8"}  # fmt: skip
    proc = start(env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_ready(proc, url)
        page, errors = open_page(browser, url)
        assert page.locator("path.region[data-id=O1]").count() == 1
        assert "hidden" not in page.locator("path.region[data-id=O1]").get_attribute("class")
        page.check("input[name=mode][value=polyline]")
        for x, y in [(3.0, 7.5), (3.0, 10.5)]:  # clips the obstacle in mode +-
            click_at(page, x, y)
        assert "obstacle 0, leg 2 distal" in check(page)
        page.check("input[name=mode][value=obstacle]")
        assert page.locator("#export").is_disabled()
        click_at(page, 10.0, 8.0)
        click_at(page, 10.5, 8.0)
        assert page.locator("circle.new-obstacle").count() == 1 and not page.locator("#export").is_disabled()
        with page.expect_download() as dl:
            page.click("#export")
        exported = json.loads(Path(dl.value.path()).read_text())
        assert exported["obstacles"][0] == design["obstacles"][0]
        new = exported["obstacles"][1]
        assert new["type"] == "circle" and np.allclose(new["center"], [10, 8], atol=0.05)  # a pixel
        assert abs(new["radius"] - 0.5) < 0.05
        assert "python -m app build --design" in page.inner_text("#task-info")
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "viewer-obstacle.png"))
        assert errors == []
        page.close()
    finally:
        assert stop(proc)


def in_both(model) -> np.ndarray:
    """A point with configurations in N1 and in N2 (the fills overlap there), away from other regions."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(*model.box, size=(20_000, 2))
    for p in pts:
        ring = p + 0.1 * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
        loc = locate(model, ring)
        reg = np.where(loc.aspect >= 0, model.region_of[np.maximum(loc.aspect, 0)], -1)
        if all({0, 1} <= set(r.tolist()) - {-1} for r in reg):
            return p
    raise AssertionError("no such point")


def pixel(png: bytes, sx: float, sy: float) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))[round(sy), round(sx)].astype(int)


def test_points_numbered_axes_and_swatches_as_drawn(browser, base, paper_model):
    """Issue 27: task points are numbered as the answer's 'point i'; the axes' tick labels sit
    where their values are; each legend swatch is the colour its region is drawn in (translucent
    over the workspace), the N-regions' overlap included."""
    page, errors = open_page(browser, base)
    pts = [(3.5, 8.0), (1.0, 10.0), (6.0, 6.0)]
    for x, y in pts:
        click_at(page, x, y)
    for i, (x, y) in enumerate(pts):
        box = page.locator(f"text.task-label[data-index='{i}']").bounding_box()
        assert page.text_content(f"text.task-label[data-index='{i}']") == str(i)
        sx, sy = page.evaluate(f"window.viewer.toScreen({x}, {y})")
        assert 0 < box["x"] - sx < 20 and 0 < sy - (box["y"] + box["height"]) < 20, (box, sx, sy)  # up right
        dot = page.locator(f"circle.task-point[data-index='{i}']").bounding_box()
        assert dot["width"] >= 10 and abs(dot["x"] + dot["width"] / 2 - sx) < 1.5
    assert "point 0:" in check(page) and "point 2:" in check(page)
    for axis, k in (("x", 0), ("y", 1)):
        labels = page.eval_on_selector_all(
            f"text.tick-label.{axis}",
            "(ts) => ts.map((t) => [Number(t.dataset.value), t.textContent, "
            "...Object.values(t.getBoundingClientRect().toJSON())])",
        )
        values = [v for v, *_ in labels]
        steps = np.diff(values)
        assert len(values) >= 4 and np.allclose(steps, steps[0]) and steps[0] > 0
        lo, hi = paper_model.box
        assert values[0] <= lo[k] + steps[0] and values[-1] >= hi[k] - steps[0]  # the workspace is covered
        for v, text, x, y, w, h, *_ in labels:
            assert float(text) == pytest.approx(v)
            sx, sy = page.evaluate(f"window.viewer.toScreen({v if k == 0 else 0}, {v if k == 1 else 0})")
            if axis == "x":
                assert abs(x + w / 2 - sx) < 2  # centred under its value
            else:
                assert abs(y + h / 2 - sy) < 4  # level with its value
    page.click("#clear")
    shot = page.screenshot()
    centre = "(({x, y, width, height}) => [x + width / 2, y + height / 2])"
    swatch = page.eval_on_selector_all(
        "#layers li",
        "(ls) => ls.map((l) => [l.dataset.id || 'overlap:' + l.dataset.overlap, "
        f"...{centre}(l.querySelector('.swatch').getBoundingClientRect())])",
    )
    swatches = {name: pixel(shot, x, y) for name, x, y in swatch}
    for name, point in (("N1", only_in(paper_model, 0)), ("N2", only_in(paper_model, 1)),
                        ("overlap:+-", in_both(paper_model))):  # fmt: skip
        sx, sy = page.evaluate(f"window.viewer.toScreen({point[0]}, {point[1]})")
        drawn = pixel(shot, sx, sy)
        assert np.abs(drawn - swatches[name]).max() <= 6, (name, drawn, swatches[name])
    assert np.abs(swatches["N1"] - swatches["N2"]).max() > 30  # the check can tell the colours apart
    assert errors == []
    page.close()


def test_an_infeasible_task_draws_each_point_s_configuration(browser, base, paper_model):
    """Issue 27: an infeasible point-to-point answer still shows each reachable point's
    configuration (and Play steps through them); a point outside the workspace is crossed out."""
    page, errors = open_page(browser, base)
    a, b = only_in(paper_model, 0), only_in(paper_model, 1)
    far = [3.5, paper_model.box[0][1] + 0.5]  # inside the view, below the workspace's lowest cusp
    assert httpx.post(base + "/feasible/point-to-point", json={"points": [far]}).json()["diagnostics"][
        "outside_workspace"] == [0]  # fmt: skip
    for x, y in (a, b, far):
        click_at(page, x, y)
    text = check(page)
    assert text.startswith("not feasible") and "point 0: configuration" in text and "point 1: configuration" in text
    drawn = page.eval_on_selector_all("g.answer polyline.link", "(ls) => ls.map((l) => l.getAttribute('points'))")
    assert len(drawn) == 2
    task = page.evaluate("window.viewer.state.task")
    for points, p in zip(drawn, task[:2], strict=True):
        tip = [float(c) for c in points.split()[2].split(",")]  # base, elbow, P, elbow, base
        assert np.allclose(tip, p, atol=1e-9)
    for p, want in zip(task[:2], ("N1", "N2"), strict=True):
        one = httpx.post(base + "/feasible/point-to-point", json={"points": [p]}).json()
        assert one["region"] == want and f"({want})" in text
    assert page.locator("path.outside[data-index='2']").count() == 1
    assert not page.locator("#play").is_disabled()
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-infeasible.png"))
    page.click("#play")
    page.wait_for_timeout(900)
    assert page.locator("g.current polyline.link").count() == 1
    assert errors == []
    page.close()


def test_play_animates_the_plan_and_downloads_it(browser, base):
    """Play draws the answer's motion plan (the same request with `plan`), each frame the linkage of
    the plan's own joints (elbows computed here: A_j + a_j (cos q_j, sin q_j)), in time order from
    the first point to the last, through the branch change; Download plan saves it as JSON (the
    API's plan) and as CSV (time, then one column per joint)."""
    page, errors = open_page(browser, base)
    for x, y in [[3.5, 8.0], [8.0, 3.0]]:
        click_at(page, x, y)
    check(page)
    task = page.evaluate("window.viewer.state.task")  # the clicks, to the page's rounding
    want = httpx.post(base + "/feasible/point-to-point", json={"points": task, "plan": {}}, timeout=60).json()["plan"]
    pts = want["points"]
    page.evaluate("window.viewer.state.playStep = 10")
    page.click("#play")
    page.wait_for_selector("body[data-playing=true]", timeout=60_000)
    page.wait_for_selector("body[data-playing=false]", timeout=60_000)
    played = page.evaluate("window.viewer.state.played")
    m = httpx.get(base + "/manipulator").json()["design"]
    index = [f["index"] for f in played]
    assert index[0] == 0 and index[-1] == len(pts) - 1 and index == sorted(set(index)) and len(played) >= 100
    gap = np.diff([p["time_from_start"] for p in pts]).max()
    assert np.diff([pts[i]["time_from_start"] for i in index]).max() <= want["duration"] / 150 + gap  # even in time
    for f in played:
        p = pts[f["index"]]
        assert f["pose"] == p["pose"] and f["joints"] == p["positions"]
        drawn = np.array([float(v) for v in f["linkage"].replace(",", " ").split()]).reshape(-1, 2)
        elbows = [np.asarray(m["bases"][j]) + m["proximal"][j] * np.array([np.cos(q), np.sin(q)])
                  for j, q in enumerate(p["positions"])]  # fmt: skip
        assert np.allclose(drawn, [m["bases"][0], elbows[0], p["pose"], elbows[1], m["bases"][1]], atol=1e-9)
    vias = [f for f in played if f["via"]]
    assert len(vias) == 2 and vias[0]["pose"] == vias[1]["pose"]  # the branch change: left, entered
    assert f"plan: {len(pts)} points" in page.inner_text("#plan-info")
    with page.expect_download() as dl:
        page.click("#plan-json")
    assert json.loads(Path(dl.value.path()).read_text()) == want
    with page.expect_download() as dl:
        page.click("#plan-csv")
    rows = Path(dl.value.path()).read_text().splitlines()
    assert rows[0] == "time_from_start,theta1,theta2" and len(rows) == len(pts) + 1
    for row, p in zip(rows[1:], pts, strict=True):
        assert [float(v) for v in row.split(",")] == [p["time_from_start"], *p["positions"]]
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-plan.png"))
    assert errors == []
    page.close()
