"""Logging in: exchange the token once for the session cookie; the login page."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Request, Response
from fastapi.responses import FileResponse

from app.api.deps import AppCredentials
from app.api.errors import Unauthorized, responses
from app.api.schemas.service import SessionOut, TokenLogin
from app.api.security import AUTH_SCOPE_KEY, SESSION_SCOPE_KEY, clear_cookie_headers

router = APIRouter(tags=["session"])
LOGIN_PAGE = Path(__file__).resolve().parents[2] / "frontend_static" / "login.html"


@router.get("/login", include_in_schema=False)
async def login_page() -> FileResponse:
    return FileResponse(LOGIN_PAGE, headers={"Cache-Control": "no-store"})


@router.post("/api/session", status_code=204, responses=responses(401, 413, 422))
async def log_in(body: TokenLogin, credentials: AppCredentials) -> Response:
    """Set the HttpOnly session cookie (and the CSRF cookie) for a correct token."""
    if not credentials.token_ok(body.token):
        raise Unauthorized("wrong token (it is printed by `lcn serve` and kept in DATA_DIR/token)")
    response = Response(status_code=204)
    response.raw_headers.extend(credentials.new_session())
    return response


@router.get("/api/session", response_model=SessionOut, responses=responses(401))
async def session_info(request: Request, credentials: AppCredentials) -> SessionOut:
    """How this request was authenticated, and the CSRF value a cookie session must send."""
    via = request.scope[AUTH_SCOPE_KEY]
    session_id = request.scope.get(SESSION_SCOPE_KEY)
    csrf = credentials.csrf_for(session_id) if via == "cookie" else None
    return SessionOut(authenticated=True, via=via, csrf_token=csrf)


@router.delete("/api/session", status_code=204, responses=responses(401))
async def log_out(request: Request, credentials: AppCredentials) -> Response:
    """End this session on the server (its cookie stops working at once) and clear the cookies."""
    credentials.end_session(request.scope.get(SESSION_SCOPE_KEY))
    response = Response(status_code=204)
    response.raw_headers.extend(clear_cookie_headers())
    return response
