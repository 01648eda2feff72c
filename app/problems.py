"""RFC 9457 problem details for every error the service returns."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from region_engine import CURVE_TYPES, DesignError, QueryError

PROBLEM = "application/problem+json"
TITLES = {
    400: "Bad request",
    401: "Unauthorized",
    404: "Not found",
    405: "Method not allowed",
    413: "Request too large",
    409: "Conflict",
    415: "Unsupported media type",
    422: "Invalid request",
    429: "Too many requests",
    500: "Internal error",
    503: "Not ready",
    507: "Insufficient storage",
}


class ProblemError(Exception):
    """Raised by routes for a problem response."""

    def __init__(
        self,
        status: int,
        detail: str,
        field: str | None = None,
        kind: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status, self.detail, self.field, self.kind, self.headers = status, detail, field, kind, headers


def problem(
    status: int,
    detail: str,
    field: str | None = None,
    kind: str | None = None,
    headers: dict[str, str] | None = None,
    **extra: Any,
) -> JSONResponse:
    slug = kind or TITLES.get(status, "error").lower().replace(" ", "-")
    body = {
        "type": f"https://trajectory-feasibility.invalid/problems/{slug}",
        "title": TITLES.get(status, "Error"),
        "status": status,
        "detail": detail,
        "field": field,
        **extra,
    }
    return JSONResponse(body, status_code=status, media_type=PROBLEM, headers=headers)


def _field(loc: tuple[Any, ...]) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path") and p not in CURVE_TYPES]
    # pydantic names union members by their tag (dropped above) or by a function name: keep the data path only
    parts = [p for p in parts if not p.startswith(("function-", "tagged-union["))]
    return ".".join(parts) or "body"


METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")


def allowed_methods(request: Request) -> list[str]:
    """The methods some route of the app answers at the request's path (asked of the router
    itself: a path may be served by several routes, one per method)."""
    routes = request.app.router.routes
    return [m for m in METHODS if any(r.matches({**request.scope, "method": m})[0] == Match.FULL for r in routes)]


def install(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{"field": _field(tuple(e.get("loc", ()))), "reason": e.get("msg", "invalid")} for e in exc.errors()]
        first = errors[0] if errors else {"field": "body", "reason": "invalid"}
        if first["reason"].startswith("JSON decode error"):
            return problem(
                422,
                f"body is not valid JSON: {exc.errors()[0].get('ctx', {}).get('error', '')}".strip(),
                "body",
                "invalid-json",
            )
        return problem(422, f"{first['field']}: {first['reason']}", first["field"], "invalid-request", errors=errors)

    @app.exception_handler(QueryError)
    async def _query(_: Request, exc: QueryError) -> JSONResponse:
        return problem(
            422,
            f"{exc.field}: {exc.reason}",
            exc.field,
            "invalid-request",
            errors=[{"field": exc.field, "reason": exc.reason}],
        )

    @app.exception_handler(DesignError)
    async def _design(_: Request, exc: DesignError) -> JSONResponse:
        errors = [{"field": f, "reason": r} for f, r in exc.errors]
        return problem(422, f"{exc.field}: {exc.reason}", exc.field, "invalid-design", errors=errors)

    @app.exception_handler(ProblemError)
    async def _problem(_: Request, exc: ProblemError) -> JSONResponse:
        return problem(exc.status, exc.detail, exc.field, exc.kind, headers=exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        if exc.status_code == 400:  # FastAPI could not parse the body: an invalid request like any other
            return problem(422, f"body: {exc.detail}", "body", "invalid-json")
        headers = exc.headers
        if exc.status_code == 405:  # RFC 9110: every method the target resource supports, not one route's
            headers = {**(headers or {}), "Allow": ", ".join(allowed_methods(request))}
        return problem(exc.status_code, str(exc.detail), headers=headers)

    @app.exception_handler(Exception)
    async def _crash(_: Request, exc: Exception) -> JSONResponse:  # never expected: a bug
        return problem(500, f"internal error: {type(exc).__name__}")


ERROR_TEXT = {
    401: "missing or wrong Bearer key (FEASIBILITY_API_KEY)", 404: "unknown id",
    409: "the design is still building, failed, or is the default one",
    413: "more points than the limit, or a body too large", 415: "body is not JSON", 422: "invalid request",
    429: "build queue full (Retry-After)", 503: "model not loaded yet",
    507: "the design store (FEASIBILITY_CACHE_DIR) has no room left: nothing was registered",
}  # fmt: skip


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` of a route that may answer these problem statuses."""
    from .schemas import Problem

    return {c: {"model": Problem, "description": ERROR_TEXT[c], "content": {PROBLEM: {}}} for c in codes}
