"""Shared route dependencies: the app's services and the operator's bearer-token check."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from auslun_core.mission import Mission, MissionError
from gcs_server.runtime import Runtime
from gcs_server.store import Store
from gcs_server.tokens import TokenStore

_bearer = HTTPBearer(auto_error=False)


def get_store(request: Request) -> Store:
    store: Store = request.app.state.store
    return store


def get_runtime(request: Request) -> Runtime:
    runtime: Runtime = request.app.state.runtime
    return runtime


def require_token(request: Request,
                  cred: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """Control endpoints need the operator's ``Authorization: Bearer <token>`` (the ``token``
    file of the data directory, read again when it changes): 401 without it or with a wrong one,
    403 with the viewer's (``viewer-token``).  The console's session cookie never commands
    (:mod:`gcs_server.access`)."""
    tokens: TokenStore = request.app.state.tokens
    role = tokens.role_of(cred.credentials) if cred is not None else None
    if role == "viewer":
        raise HTTPException(status.HTTP_403_FORBIDDEN, "the viewer token is read-only: commands need the "
                            "operator token (the token file of the data directory)")
    if role != "operator":
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "missing or wrong bearer token (see the token file "
                            "in the data directory)", headers={"WWW-Authenticate": "Bearer"})


StoreDep = Annotated[Store, Depends(get_store)]
#: the ``Authorization: Bearer`` credential if any (in the OpenAPI schema as the HTTPBearer scheme)
BearerDep = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
Auth = Depends(require_token)


def unprocessable(field: str, reason: str, where: str = "body") -> HTTPException:
    """422 in FastAPI's shape, with the field and the reason spelled out."""
    loc = [where, *[p for p in field.replace("]", "").replace("[", ".").split(".") if p]]
    return HTTPException(422,
                         [{"loc": loc, "msg": f"{field}: {reason}", "type": "value_error", "field": field,
                           "reason": reason}])


def validated_mission(body: Any) -> Mission:
    try:
        return Mission.from_dict(body)
    except MissionError as exc:
        raise unprocessable(exc.field, exc.reason) from exc
