"""POST /api/session: the console's token traded for a session cookie; DELETE: the cookie cleared.

Browsers put no ``Authorization`` header on a WebSocket, an iframe or an image, so off loopback
the console posts its token here (as ``Authorization: Bearer``) and gets an HttpOnly,
SameSite=Strict cookie (Secure over HTTPS) that its fetches, ``/ws/state``, ``/ws/video`` and the 3D
scene's iframe then carry.  The cookie reads and watches; commands still need the operator's
bearer token (:mod:`gcs_server.tokens`, :mod:`gcs_server.access`).  It lasts
:data:`~gcs_server.tokens.SESSION_TTL_S` and the console renews it while open; rotating the token
ends it.
"""

from __future__ import annotations

import time
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response, status

from gcs_server.access import session_cookie_name
from gcs_server.api.deps import BearerDep
from gcs_server.settings import Settings
from gcs_server.tokens import SESSION_TTL_S, TokenStore, make_session

router = APIRouter(prefix="/api", tags=["health"])


@router.post("/session")
def open_session(request: Request, response: Response, cred: BearerDep) -> dict[str, Any]:
    """Set the session cookie for the bearer token's role (the operator's or the viewer's; 401
    otherwise).  Answers the role, the cookie's life and whether reads need a token here."""
    tokens: TokenStore = request.app.state.tokens
    settings: Settings = request.app.state.settings
    role = tokens.role_of(cred.credentials) if cred is not None else None
    token = tokens.token(role) if role is not None else None
    if role is None or token is None:
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token: the operator's or the "
                            "viewer's (token, viewer-token in the data directory)",
                            headers={"WWW-Authenticate": "Bearer"})
    response.set_cookie(session_cookie_name(settings), make_session(role, token, time.time()), max_age=SESSION_TTL_S,
                        path="/", httponly=True, samesite="strict", secure=request.url.scheme == "https")
    return {"status": "ok", "role": role, "expires_in_s": SESSION_TTL_S,
            "reads_need_token": settings.reads_need_token}


@router.delete("/session", status_code=status.HTTP_204_NO_CONTENT)
def close_session(request: Request, response: Response) -> None:
    """Clear the session cookie (nothing is kept on the server)."""
    settings: Settings = request.app.state.settings
    response.delete_cookie(session_cookie_name(settings), path="/", httponly=True, samesite="strict",
                           secure=request.url.scheme == "https")
