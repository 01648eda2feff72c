"""The viewer with a 3-DOF design's obstacles (issue 26), in real headless Chromium against a real
uvicorn: the obstacle is drawn on the projection and on every phi slice, where the service's GeoJSON
puts it (a circle of its centre and radius); a circle drawn on the page registers the design with
it added (at the 3-DOF rebuild resolution) and, once ready, the page draws both obstacles."""

from __future__ import annotations

import json

import httpx
import numpy as np
import pytest
import reference3 as ref
import test_viewer
from server import serve, stop
from test_viewer import click_at, open_page
from test_viewer_three_dof import drawn_regions, same_regions, served_regions, slide

browser = test_viewer.browser
SPLIT = {"type": "circle", "center": [20.0, 5.0], "radius": 3.0}
DESIGN = {**ref.INNOCENTI_3RPR, "obstacles": [SPLIT]}


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    root = tmp_path_factory.mktemp("rpr-obstacle")
    (root / "design.json").write_text(json.dumps(DESIGN))
    env = {"FEASIBILITY_CACHE_DIR": str(root / "cache"), "FEASIBILITY_MANIPULATOR": str(root / "design.json"),
           "FEASIBILITY_RESOLUTION": "5"}  # fmt: skip
    proc, base = serve(env)
    yield base
    assert stop(proc)


def _circle(coords: np.ndarray, center: list[float], radius: float) -> bool:
    pts = coords.reshape(-1, 2)
    return len(pts) > 100 and np.allclose(np.hypot(*(pts - center).T), radius, atol=1e-3)


@pytest.mark.slow
def test_obstacles_on_every_slice_and_rebuild(browser, served):
    page, errors = open_page(browser, served)
    drawn = drawn_regions(page)
    assert same_regions(drawn, served_regions(served, projection="xy"))
    assert _circle(drawn["O1"], SPLIT["center"], SPLIT["radius"])
    for phi in (0.3, -2.5):
        slide(page, phi)
        drawn = drawn_regions(page)
        assert same_regions(drawn, served_regions(served, phi=phi))
        assert _circle(drawn["O1"], SPLIT["center"], SPLIT["radius"])
    # a drawn circle: the design registered with it added, then the page switches to it
    page.check("input[name=mode][value=obstacle]")
    click_at(page, -20.0, 10.0)
    click_at(page, -18.0, 10.0)
    (cx, cy, *_), (px, py, *_) = page.evaluate("window.viewer.state.task")  # clicks land on pixels
    mine = {"type": "circle", "center": [cx, cy], "radius": round(float(np.hypot(px - cx, py - cy)), 3)}
    assert np.hypot(cx + 20, cy - 10) < 0.5 and abs(mine["radius"] - 2) < 0.5
    page.click("#rebuild")
    page.wait_for_function("/ready|failed|not accepted/.test(document.getElementById('build-status').textContent)",
                           timeout=120_000)  # fmt: skip
    assert "ready" in page.inner_text("#build-status"), page.inner_text("#build-status")
    listed = httpx.get(served + "/manipulators").json()["manipulators"]
    entry = next(e for e in listed if len(e["design"].get("obstacles", [])) == 2)
    assert entry["resolution"] == 5
    assert entry["design"]["obstacles"][1] == mine
    page.wait_for_function("document.body.dataset.regions.includes('/manipulators/')", timeout=60_000)
    drawn = drawn_regions(page)
    assert _circle(drawn["O1"], SPLIT["center"], SPLIT["radius"]) and _circle(drawn["O2"], [cx, cy], mine["radius"])
    assert errors == []
    page.close()
