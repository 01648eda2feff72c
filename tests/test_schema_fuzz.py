"""Schema-driven fuzzing (schemathesis) of every operation, positive and negative data."""

from __future__ import annotations

import tempfile

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from app.main import create_app
from app.registry.registry import Registry
from app.registry.service import Service
from app.settings import Settings

# designs the schema describes get registered: one build at a time, none waiting, each stopped at 1000 cells
SETTINGS = Settings(cache_dir=tempfile.mkdtemp(prefix="fuzz-cache-"), resolution=9, max_points=200, build_queue=0,
                    max_cells=1000)  # fmt: skip
APP = create_app(SETTINGS)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)
schema.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]


@pytest.fixture(scope="module", autouse=True)
def _service():
    service = Service.start(SETTINGS)  # the lifespan's work, without a server
    service.model.geometry  # noqa: B018
    APP.app.state.registry = Registry(SETTINGS, service)
    yield
    APP.app.state.registry.close()


@schema.parametrize()
@settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_every_operation(case):
    case.call_and_validate(checks=CHECKS)
