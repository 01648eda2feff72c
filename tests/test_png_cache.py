"""regions.png kept beside the model is served only if the current renderer drew it: a picture
from an older renderer (no version, or another RENDER_VERSION) is drawn again and replaced, and
its entity tag changes with the version (a client's revalidation gets the new picture)."""

from __future__ import annotations

import io

import matplotlib.pyplot as plt
import pytest

import app.formats.png_version as version
import app.formats.render as render
from app.registry.service import Service
from app.settings import Settings
from region_engine import build_model, paper_design
from region_engine.persistence import load, model_dir, save


@pytest.fixture(scope="module")
def small_model():
    return build_model(paper_design(), depth=6)


@pytest.fixture
def counted(monkeypatch):
    """render_png, counting its calls."""
    calls = []
    real = render.render_png

    def counting(model):
        calls.append(model)
        return real(model)

    monkeypatch.setattr(render, "render_png", counting)
    return calls


def _service(model, cache):
    """A service as a (re)started server holds it: the model loaded from the cache directory."""
    loaded = load(cache, model.mechanism, model.depth)
    assert loaded is not None
    return Service(loaded, Settings(cache_dir=cache), "cache", [], 0.0, cache)


def _older_picture(**metadata: str) -> bytes:
    """A real PNG as an older renderer wrote it (matplotlib, without this renderer's version)."""
    fig, ax = plt.subplots(figsize=(2, 2), dpi=50)
    ax.plot([0, 1], [1, 0])
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata=metadata or None)
    plt.close(fig)
    return buf.getvalue()


@pytest.mark.parametrize("metadata", [{}, {version.VERSION_KEY: str(version.RENDER_VERSION - 1)}])
def test_an_older_renderers_picture_is_drawn_again_and_replaced(tmp_path, small_model, counted, metadata):
    save(small_model, tmp_path)
    path = model_dir(tmp_path, small_model.mechanism, small_model.depth) / "regions.png"
    old = _older_picture(**metadata)
    assert version.render_version(old) == (version.RENDER_VERSION - 1 if metadata else None)
    path.write_bytes(old)

    served = _service(small_model, tmp_path).png()
    assert served != old and served[:4] == b"\x89PNG"
    assert len(counted) == 1  # drawn by the current renderer
    assert version.render_version(served) == version.RENDER_VERSION
    assert path.read_bytes() == served  # the old file replaced

    # a later start (a new service on the same cache) serves the file, without drawing it again
    again = _service(small_model, tmp_path).png()
    assert again == served and len(counted) == 1


def test_a_renderer_upgrade_draws_again_and_changes_the_entity_tag(tmp_path, small_model, counted, monkeypatch):
    save(small_model, tmp_path)
    first = _service(small_model, tmp_path)
    data, tag = first.png(), first.png_etag
    assert len(counted) == 1 and first.png() == data and len(counted) == 1  # kept in memory too

    monkeypatch.setattr(version, "RENDER_VERSION", version.RENDER_VERSION + 1)  # the renderer changed
    later = _service(small_model, tmp_path)
    upgraded = later.png()
    assert len(counted) == 2 and version.render_version(upgraded) == version.RENDER_VERSION
    assert later.png_etag != tag  # If-None-Match with the old picture's tag gets the new one
    path = model_dir(tmp_path, small_model.mechanism, small_model.depth) / "regions.png"
    assert version.render_version(path.read_bytes()) == version.RENDER_VERSION


def test_the_picture_route_revalidates_against_the_versioned_tag(tmp_path):
    from fastapi.testclient import TestClient

    from app.main import create_app

    app = create_app(Settings(cache_dir=tmp_path, resolution=6))
    with TestClient(app) as c:
        r = c.get("/regions.png")
        assert r.status_code == 200 and version.render_version(r.content) == version.RENDER_VERSION
        tag = r.headers["etag"]
        assert f"-r{version.RENDER_VERSION}" in tag
        assert c.get("/regions.png", headers={"If-None-Match": tag}).status_code == 304
        stale = tag.replace(f"-r{version.RENDER_VERSION}", "")  # the tag an older server gave
        assert c.get("/regions.png", headers={"If-None-Match": stale}).status_code == 200
