"""The API's error answers, as the OpenAPI document states them.

Every error is JSON with a ``detail``: a sentence (:class:`ErrorMessage`: 401, 404, 405, 409,
415) or, for bad input (422), one entry per offending field with its dotted name and the
reason (:class:`ValidationErrors`, from :func:`gcs_server.api.deps.unprocessable` and from the
request validation handler of :mod:`gcs_server.app`).  Routes list the codes they can answer
with :func:`errors`; the 401 of the token-protected routes is added to the document for every
operation that declares the bearer scheme (:mod:`gcs_server.openapi`), and the 422 of every
route that takes parameters or a body carries :class:`ValidationErrors`.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class ErrorMessage(BaseModel):
    """An error in one sentence."""

    detail: str = Field(description="what went wrong, in plain words")


class FieldError(BaseModel):
    """One refused field."""

    loc: list[str | int] = Field(description="where: 'body', 'query' or 'path', then the field's path")
    msg: str = Field(description="'<field>: <reason>'")
    type: str = Field(description="the kind of error ('value_error' for the domain's rules)")
    field: str = Field(description="the dotted field name, as the mission file spells it (e.g. search.ring_overlap)")
    reason: str = Field(description="why it is refused")


class ValidationErrors(BaseModel):
    """Bad input: each offending field with the reason.  Nothing was stored."""

    detail: list[FieldError]


#: what each error code means on this API (the default description of the document)
MEANING: dict[int, str] = {
    401: "missing or wrong bearer token",
    404: "no such resource",
    409: "not possible in the current state (the reason is given)",
    415: "unsupported content type",
    422: "bad input: each field and the reason; nothing was stored",
}


def errors(*codes: int, **why: str) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` of a route for these error codes; ``why`` (``e404="no mission"``) says
    what the code means on that route."""
    out: dict[int | str, dict[str, Any]] = {}
    for code in codes:
        model = ValidationErrors if code == 422 else ErrorMessage
        # JSON whatever the route's own media type (a CSV route's 404 is JSON too); the
        # components are put in the document by gcs_server.openapi
        schema = {"$ref": f"#/components/schemas/{model.__name__}"}
        out[code] = {"description": why.get(f"e{code}", MEANING[code]),
                     "content": {"application/json": {"schema": schema}}}
    return out


__all__ = ["MEANING", "ErrorMessage", "FieldError", "ValidationErrors", "errors"]
