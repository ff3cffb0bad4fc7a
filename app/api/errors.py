"""One error format for every answer that is not a success.

``{"status": 422, "error": "invalid", "message": "...", "fields": [{"field": "seed", "value": -1,
"message": "...", "allowed": ">= 0"}]}``: 404 an unknown id, 409 a conflicting state, 422 bad
input (every bad field named, with its value and what is allowed), 503 a part that is not there.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.db.engine import RegistryUnavailable
from app.jobs.errors import RunConflict
from lcn_core.errors import ConfigError
from lcn_core.settings import error_path

CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "too_large",
    422: "invalid",
    503: "unavailable",
}


class FieldError(BaseModel):
    field: str = Field(description="Dotted path of the bad field, e.g. 'stage_overrides.0.episodes'.")
    value: Any = Field(None, description="The value that was sent (absent when the field was missing).")
    message: str
    allowed: str | None = Field(
        None, description="What the field accepts, e.g. '>= 1' or \"'fast', 'thesis'\"."
    )


class ErrorBody(BaseModel):
    status: int
    error: str = Field(description="not_found, conflict, invalid, unavailable, unauthorized, ...")
    message: str
    fields: list[FieldError] = Field(default_factory=list)


class ApiError(Exception):
    status = 400

    def __init__(self, message: str, fields: list[FieldError] | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.fields = fields or []


class Unauthorized(ApiError):
    status = 401


class NotFound(ApiError):
    status = 404


class Conflict(ApiError):
    status = 409


class Invalid(ApiError):
    status = 422


class Unavailable(ApiError):
    status = 503


def responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries in the error format, for a route's documented failures."""
    described = {
        401: "missing or wrong token",
        404: "no such id",
        409: "the resource is in a state that does not allow this",
        413: "the body is larger than this route reads",
        422: "bad input: the fields, their values and what is allowed",
        503: "a part this needs is not available",
    }
    return {s: {"model": ErrorBody, "description": described.get(s, CODES.get(s, ""))} for s in statuses}


def error_response(status: int, message: str, fields: list[FieldError] | None = None) -> JSONResponse:
    body = ErrorBody(status=status, error=CODES.get(status, "error"), message=message, fields=fields or [])
    return JSONResponse(jsonable_encoder(body), status_code=status)


def _allowed(error: dict[str, Any]) -> str | None:
    """Pydantic's constraint context as a short human rule."""
    context = error.get("ctx") or {}
    rules = [
        f"{symbol} {context[key]}"
        for key, symbol in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<"))
        if key in context
    ]
    if "expected" in context:
        rules.append(str(context["expected"]))
    for key, text in (("min_length", "at least {} long"), ("max_length", "at most {} long")):
        if key in context:
            rules.append(text.format(context[key]))
    if "pattern" in context:
        rules.append(f"matches {context['pattern']}")
    if not rules and error.get("type", "").endswith("_type"):
        rules.append(error["type"].removesuffix("_type").replace("_", " "))
    return ", ".join(rules) or None


def _safe(value: Any) -> Any:
    try:
        return jsonable_encoder(value)
    except Exception:  # an input pydantic could not even parse
        return repr(value)


def validation_fields(errors: list[dict[str, Any]]) -> list[FieldError]:
    fields = []
    for error in errors:
        location = list(error_path(error))
        if location and location[0] in ("body", "query", "path", "header", "cookie"):
            location = location[1:] or location
        fields.append(
            FieldError(
                field=".".join(location) or "body",
                value=None if error.get("type") == "missing" else _safe(error.get("input")),
                message=error.get("msg", "invalid"),
                allowed=_allowed(error),
            )
        )
    return fields


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(_: Request, error: ApiError) -> JSONResponse:
        return error_response(error.status, error.message, error.fields)

    @app.exception_handler(ConfigError)
    async def _config_error(_: Request, error: ConfigError) -> JSONResponse:
        rule = (
            error.message.split("; got ")[0].removeprefix("must be ") if "must be" in error.message else None
        )
        return error_response(
            422, str(error), [FieldError(field=error.field, message=error.message, allowed=rule)]
        )

    @app.exception_handler(RunConflict)
    async def _run_conflict(_: Request, error: RunConflict) -> JSONResponse:
        return error_response(409, str(error))

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, error: RequestValidationError) -> JSONResponse:
        fields = validation_fields(list(error.errors()))
        summary = "; ".join(f"{f.field}: {f.message}" for f in fields[:3])
        return error_response(422, f"invalid input: {summary}", fields)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, error: StarletteHTTPException) -> JSONResponse:
        if error.status_code == 400:  # FastAPI's "error parsing the body": bad input like any other
            field = FieldError(field="body", message=str(error.detail), allowed="a JSON document")
            return error_response(422, f"invalid input: body: {error.detail}", [field])
        response = error_response(error.status_code, str(error.detail))
        response.headers.update(error.headers or {})
        return response

    @app.exception_handler(RegistryUnavailable)
    async def _registry(_: Request, error: RegistryUnavailable) -> JSONResponse:
        return error_response(503, str(error))
