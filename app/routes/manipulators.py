"""Designs as resources: register (built in a child process), list, status, delete."""

from __future__ import annotations

import hmac
import json
from typing import Annotated, Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from pydantic import JsonValue, RootModel

from region_engine import PAPER_DESIGN

from ..problems import ProblemError, responses
from ..schemas import DesignList, DesignRegistration, DesignStatus
from .bodies import body_schema, parse_body
from .designs import ID, registry_of

router = APIRouter(tags=["manipulators"])
DesignId = Annotated[str, ID]
AnyJson = RootModel[JsonValue]  # the body as JSON: the registry names what is wrong with it as a design


def _authorised(request: Request) -> None:
    """POST and DELETE /manipulators need `Authorization: Bearer <key>` when a key is set: the
    scheme (any case), one space, the exact key (RFC 6750; the server strips only the value's
    surrounding spaces and tabs, so nothing else around the key passes)."""
    key = request.app.state.settings.api_key
    if key is None:
        return
    scheme, _, given = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(given.encode("latin-1"), key.encode()):
        raise ProblemError(401, "send Authorization: Bearer <FEASIBILITY_API_KEY>", "Authorization",
                           "unauthorized", headers={"WWW-Authenticate": "Bearer"})  # fmt: skip


def _unknown(manipulator_id: str) -> ProblemError:
    return ProblemError(404, f"no design {manipulator_id!r}", "id", "unknown-design")


@router.post(
    "/manipulators",
    response_model=DesignStatus,
    status_code=202,
    responses={
        200: {"model": DesignStatus, "description": "already registered and ready"},
        **responses(401, 413, 415, 422, 429, 503, 507),
    },
    openapi_extra=body_schema(DesignRegistration, {**PAPER_DESIGN, "resolution": 9}),
)
async def register(request: Request) -> Response:
    _authorised(request)
    design = parse_body(AnyJson, await request.body()).root
    entry, _created = await run_in_threadpool(registry_of(request).register, design)
    status = 200 if entry.status == "ready" else 202
    return Response(json.dumps(entry.public(), separators=(",", ":")), status,
                    {"Location": f"/manipulators/{entry.id}"}, media_type="application/json")  # fmt: skip


@router.get("/manipulators", response_model=DesignList, responses=responses(503))
def list_designs(request: Request) -> dict[str, Any]:
    return {"manipulators": [e.public() for e in registry_of(request).list()]}


@router.get("/manipulators/{manipulator_id}", response_model=DesignStatus, responses=responses(404, 422, 503))
def get_design(request: Request, manipulator_id: DesignId) -> dict[str, Any]:
    entry = registry_of(request).get(manipulator_id)
    if entry is None:
        raise _unknown(manipulator_id)
    return entry.public()


@router.delete(
    "/manipulators/{manipulator_id}",
    status_code=204,
    response_class=Response,
    responses=responses(401, 404, 409, 422, 503),
)
def delete_design(request: Request, manipulator_id: DesignId) -> Response:
    _authorised(request)
    if not registry_of(request).delete(manipulator_id):
        raise _unknown(manipulator_id)
    return Response(status_code=204)
