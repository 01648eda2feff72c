"""Request bodies parsed by pydantic-core straight from the bytes, for the hot routes.

Errors come out as FastAPI's RequestValidationError with the same locations and the same
"JSON decode error" reason, so the problem documents are those of every other route.
"""

from __future__ import annotations

from typing import Any, TypeVar

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)
REF = "#/components/schemas/{model}"


def parse_body(model: type[M], raw: bytes) -> M:
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        if errors and errors[0]["type"] == "json_invalid":
            bad = {"type": "json_invalid", "loc": ("body", 0), "msg": "JSON decode error", "input": {},
                   "ctx": {"error": errors[0].get("ctx", {}).get("error", "")}}  # fmt: skip
            raise RequestValidationError([bad]) from None
        errors.sort(key=lambda e: e["type"] == "extra_forbidden")  # as in python mode: the fields, then extras
        raise RequestValidationError([{**e, "loc": ("body", *e["loc"])} for e in errors]) from None


def body_schema(model: type[BaseModel], example: Any = None) -> dict[str, Any]:
    """openapi_extra declaring `model` as the required JSON request body."""
    media: dict[str, Any] = {"schema": {"$ref": REF.format(model=model.__name__)}}
    if example is not None:
        media["example"] = example
    return {"requestBody": {"content": {"application/json": media}, "required": True}}


def declare_bodies(app: FastAPI, models: list[type[BaseModel]]) -> None:
    """Add the models' schemas to the app's OpenAPI components (FastAPI adds only those it parses)."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            comps = schema.setdefault("components", {}).setdefault("schemas", {})
            for model in models:
                js = model.model_json_schema(ref_template=REF)
                for name, sub in js.pop("$defs", {}).items():
                    comps.setdefault(name, sub)
                comps.setdefault(model.__name__, js)
            app.openapi_schema = dict(schema)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
