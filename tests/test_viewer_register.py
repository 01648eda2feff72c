"""The viewer rebuilds regions for a drawn obstacle through design registration (issues 12, 13),
in real headless Chromium: draw a circle, rebuild, wait for ready, and the page's regions and
checks are the registered design's, equal to the engine's answers for that design."""

from __future__ import annotations

import re

import httpx
import numpy as np
import pytest
from server import free_port, start, stop, wait_ready
from test_viewer import ARGS, ARTIFACTS, CHROMIUM, click_at, open_page, sync_playwright

from region_engine import build_model, design_from_dict, paper_design
from region_engine.tasks import point_to_point

DEPTH = 9  # the page registers at this resolution; the default design is served at it too
OBSTACLE = ([2.3, 9.5], 0.4)  # between the legs of the paper's design
SPLIT = [[5.0, 9.9], [1.5, 11.6]]  # one N-region (N1) in the paper's design; the obstacle splits them
AROUND = [[1.5, 9.5], [3.1, 9.5]]  # either side of the obstacle: joinable in the obstacle design too


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    port = free_port()
    env = {"FEASIBILITY_CACHE_DIR": str(tmp_path_factory.mktemp("cache")), "FEASIBILITY_RESOLUTION": str(DEPTH)}
    proc = start(env, port)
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


def page_check(page, points) -> tuple[list[list[float]], str]:
    """Place the points by clicks, check, and return (the points the page placed, the answer text)."""
    page.check("input[name=mode][value=points]")
    page.click("#clear")
    for x, y in points:
        click_at(page, x, y)
    placed = page.evaluate("window.viewer.state.task")
    page.click("#check")
    page.wait_for_function("/feasible|not accepted/.test(document.getElementById('result').textContent)")
    return placed, page.inner_text("#result")


def agrees(text: str, answer: dict) -> bool:
    """The page's text states the engine's feasibility and, when feasible, its N-region."""
    if answer["feasible"]:
        return text.startswith(f"feasible in {answer['region']}:")
    return text.startswith("not feasible: " + answer["diagnostics"]["reason"])


WATCH_STATUS = """window.statuses = [];
new MutationObserver(() => window.statuses.push(document.getElementById('build-status').textContent))
  .observe(document.getElementById('build-status'), { childList: true, characterData: true, subtree: true });"""


def draw_obstacle(page, center, radius) -> None:
    page.check("input[name=mode][value=obstacle]")
    click_at(page, *center)
    click_at(page, center[0] + radius, center[1])


@pytest.mark.slow
def test_rebuild_with_a_drawn_obstacle(browser, base):
    page, errors = open_page(browser, base)
    assert page.locator("path.region[data-id=O1]").count() == 0
    assert page.locator("#rebuild").is_disabled()
    draw_obstacle(page, *OBSTACLE)
    assert not page.locator("#rebuild").is_disabled()
    page.evaluate(WATCH_STATUS)
    page.click("#rebuild")
    page.wait_for_function("document.body.dataset.design !== 'default'", timeout=120_000)
    mid = page.evaluate("document.body.dataset.design")
    status = page.inner_text("#build-status")
    assert status == f"design {mid}: ready"
    seen = page.evaluate("window.statuses")
    assert any(re.fullmatch(rf"design {mid}: (queued|building)( \d+%)?", t) for t in seen), seen  # progress shown

    # the registered design is the drawn one (the page's circle, to a pixel), built at DEPTH
    entry = httpx.get(f"{base}/manipulators/{mid}").json()
    assert entry["status"] == "ready" and entry["resolution"] == DEPTH
    (drawn,) = entry["design"]["obstacles"]
    assert drawn["type"] == "circle" and np.allclose(drawn["center"], OBSTACLE[0], atol=0.03)
    assert abs(drawn["radius"] - OBSTACLE[1]) < 0.03
    model = build_model(design_from_dict(entry["design"]), DEPTH)  # the same design, by the engine here
    default = build_model(paper_design(), DEPTH)

    # the page shows the registered design's regions: the obstacle feature and its N-regions
    assert page.locator("path.region[data-id=O1]").count() == 1
    shown = set(page.eval_on_selector_all("path.region", "ps => ps.map(p => p.dataset.id)"))
    served = {f["id"] for f in httpx.get(f"{base}/manipulators/{mid}/regions").json()["features"]}
    assert shown == served
    n_regions = {i for i in shown if i.startswith("N")}
    assert len(n_regions) == len(set(model.region_of.tolist())) > len(set(default.region_of.tolist()))

    # point-to-point through the page answers what the engine answers for that design
    placed, text = page_check(page, SPLIT)
    assert agrees(text, point_to_point(model, placed))
    assert not point_to_point(model, placed)["feasible"] and point_to_point(default, placed)["feasible"]
    placed, text = page_check(page, AROUND)
    answer = point_to_point(model, placed)
    assert answer["feasible"] and agrees(text, answer)
    assert answer["region"] != point_to_point(default, placed)["region"]  # the region ids changed
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "viewer-rebuilt.png"))

    # the select switches back to the default design: no obstacle, the default's answers
    page.select_option("#design-select", "")
    page.wait_for_function("document.body.dataset.design === 'default'")
    assert page.locator("path.region[data-id=O1]").count() == 0
    placed, text = page_check(page, SPLIT)
    assert agrees(text, point_to_point(default, placed)) and text.startswith("feasible in N1")
    # ... and to the registered one again
    page.select_option("#design-select", mid)
    page.wait_for_function(f"document.body.dataset.design === '{mid}'")
    placed, text = page_check(page, SPLIT)
    assert agrees(text, point_to_point(model, placed)) and text.startswith("not feasible")
    assert errors == []
    page.close()


def test_a_refused_design_shows_the_problem_detail(browser, base):
    page, errors = open_page(browser, base)
    draw_obstacle(page, [0.0, 0.0], 0.5)  # covers base 1
    page.click("#rebuild")
    page.wait_for_function("document.getElementById('build-status').className === 'no'")
    status = page.inner_text("#build-status")
    assert status.startswith("not accepted (422): ") and "obstacles" in status
    assert page.evaluate("document.body.dataset.design") == "default"
    assert "python -m app build --design" in page.inner_text("#task-info")  # the CLI step stays
    page.close()
    assert [e for e in errors if "422" not in e] == []  # the browser logs the refused POST itself


@pytest.mark.slow
def test_with_a_server_key_the_page_shows_401_and_the_cli_step(browser, tmp_path_factory):
    port = free_port()
    env = {"FEASIBILITY_CACHE_DIR": str(tmp_path_factory.mktemp("keyed")), "FEASIBILITY_RESOLUTION": str(DEPTH),
           "FEASIBILITY_API_KEY": "s3cret-key-123"}  # fmt: skip
    proc = start(env, port)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_ready(proc, url)
        page, errors = open_page(browser, url)
        draw_obstacle(page, *OBSTACLE)
        page.click("#rebuild")
        page.wait_for_function("document.getElementById('build-status').className === 'no'")
        status = page.inner_text("#build-status")
        assert status.startswith("not accepted (401): ") and "Bearer" in status
        assert "python -m app build --design" in status  # the way without the key
        assert httpx.get(f"{url}/manipulators").json()["manipulators"][0]["default"]
        assert len(httpx.get(f"{url}/manipulators").json()["manipulators"]) == 1  # nothing registered
        page.close()
        assert [e for e in errors if "401" not in e] == []
    finally:
        assert stop(proc)
