"""The two roles' tokens and the console's session cookie.

The data directory holds ``token`` (the operator's) and ``viewer-token`` (the viewer's), one
URL-safe secret of 32 characters each, mode 0600, made at the server's first start
(:func:`load_or_create_tokens`) or by ``auslun token rotate`` (:func:`rotate_token`, written
atomically: a temporary file in the same directory, then renamed over the old one).

Decision: a running server picks a rotated token up without a restart.  :class:`TokenStore`
looks at each file's ``stat`` (inode, size, mtime) on every check, a few microseconds, and reads
it again only when that changed; the rename of a rotation always gives a new inode, so a rotation
is seen at the very next request even within one mtime tick.  A token file that was removed or
holds less than :data:`MIN_TOKEN_CHARS` characters matches nobody (logged once) until it is
written again: never an empty token that an empty credential would match.

The session (``POST /api/session`` with a bearer token, :func:`make_session`): browsers cannot
put an ``Authorization`` header on a WebSocket, an ``<iframe>`` or an image, so the console trades
its token for an HttpOnly, SameSite=Strict cookie that carries ``role.expiry.mac``, where the
MAC is HMAC-SHA256 keyed by that role's current token.  Nothing is kept on the server; rotating a
token ends every session made with the old one; the cookie is not the token (a stolen cookie
cannot be used as a bearer token, and expires after :data:`SESSION_TTL_S`).  A session gives
read access only (REST reads, ``/ws/state``, ``/ws/video``, the 3D scene): every command needs the
operator's token in the ``Authorization`` header, which a page of another origin cannot send
(no CORS here), so a cookie never makes a forged cross-site request a command.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import logging
import os
import secrets
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

log = logging.getLogger(__name__)

Role = Literal["operator", "viewer"]
ROLES: tuple[Role, ...] = ("operator", "viewer")
#: the file of each role's token in the data directory
TOKEN_FILES: dict[Role, str] = {"operator": "token", "viewer": "viewer-token"}
#: a token file holding fewer characters than this matches nobody
MIN_TOKEN_CHARS = 16
#: a session cookie's life (s); the console renews it every few minutes while open
SESSION_TTL_S = 3600
_SESSION_CONTEXT = b"auslun-session-v1"


def new_token() -> str:
    """A fresh token: 24 random bytes, URL-safe base64 (32 characters)."""
    return secrets.token_urlsafe(24)


def token_path(data_dir: Path, role: Role) -> Path:
    return data_dir / TOKEN_FILES[role]


def write_token(path: Path, token: str) -> None:
    """Write ``token`` to ``path`` atomically with mode 0600: a reader sees the old token or
    the new one, never a partial file, and the secret is never readable by others."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)  # mkstemp: mode 0600
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(token + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o600)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def rotate_token(data_dir: Path, role: Role) -> str:
    """A new token for ``role`` written over the old one (a running server takes it at its next
    check); returns it."""
    token = new_token()
    write_token(token_path(data_dir, role), token)
    log.info("%s token rotated in %s", role, token_path(data_dir, role))
    return token


def read_token(path: Path) -> str:
    """The token in ``path``; ValueError naming the file when it is too short to be one."""
    token = path.read_text().strip()
    if len(token) < MIN_TOKEN_CHARS:
        raise ValueError(f"{path}: holds {len(token)} characters, a token has at least {MIN_TOKEN_CHARS} "
                         f"(`auslun token rotate` writes a new one)")
    return token


def load_or_create_tokens(data_dir: Path) -> tuple[dict[Role, str], list[Role]]:
    """Each role's token, created (0600) where its file is missing; returns (tokens, the roles
    whose token was created now).  A token file readable by others is made 0600 (logged).
    ValueError for a token file that holds no usable token."""
    tokens: dict[Role, str] = {}
    created: list[Role] = []
    for role in ROLES:
        path = token_path(data_dir, role)
        if path.exists():
            mode = path.stat().st_mode & 0o777
            if mode & 0o077:
                log.warning("%s was readable by others (mode %o): now 0600", path, mode)
                os.chmod(path, 0o600)
            tokens[role] = read_token(path)
        else:
            tokens[role] = new_token()
            write_token(path, tokens[role])
            created.append(role)
    return tokens, created


@dataclass
class _Cached:
    key: tuple[int, int, int] | None
    token: str | None


class TokenStore:
    """The current token of each role, read again from its file when the file changed."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = data_dir
        self._cache: dict[Role, _Cached] = {r: _Cached(None, None) for r in ROLES}

    def token(self, role: Role) -> str | None:
        """``role``'s token now (None while its file is missing or unusable)."""
        path = token_path(self.data_dir, role)
        cached = self._cache[role]
        try:
            st = path.stat()
        except OSError:
            if cached.key is not None or cached.token is not None:
                log.error("%s is gone: no %s is accepted until it is written again", path, role)
            self._cache[role] = _Cached(None, None)
            return None
        key = (st.st_ino, st.st_size, st.st_mtime_ns)
        if key != cached.key:
            try:
                token: str | None = read_token(path)
            except (OSError, ValueError) as exc:
                log.error("%s: %s; no %s is accepted until it is written again", path, exc, role)
                token = None
            else:
                if cached.token is not None and token != cached.token:
                    log.warning("the %s token changed (%s): the old one is no longer accepted", role, path)
            self._cache[role] = _Cached(key, token)
        return self._cache[role].token

    def role_of(self, secret: str | None) -> Role | None:
        """The role whose current token is ``secret`` (compared in constant time), else None."""
        if not secret:
            return None
        found: Role | None = None
        for role in ROLES:
            token = self.token(role)
            if token is not None and hmac.compare_digest(secret.encode(), token.encode()) and found is None:
                found = role
        return found


def _session_mac(token: str, role: Role, expires: int) -> str:
    msg = _SESSION_CONTEXT + f"|{role}|{expires}".encode()
    digest = hmac.new(token.encode(), msg, hashlib.sha256).digest()
    return base64.urlsafe_b64encode(digest).decode().rstrip("=")


def make_session(role: Role, token: str, now_s: float, ttl_s: int = SESSION_TTL_S) -> str:
    """The session cookie's value for ``role``, made with its current ``token``, valid until
    ``now_s + ttl_s`` (Unix time)."""
    expires = int(now_s) + ttl_s
    return f"{role}.{expires}.{_session_mac(token, role, expires)}"


def session_role(value: str | None, tokens: TokenStore, now_s: float) -> Role | None:
    """The role of a session cookie's value if it is unexpired and made with that role's current
    token, else None."""
    if not value:
        return None
    parts = value.split(".")
    if len(parts) != 3 or parts[0] not in ROLES or not parts[1].isdigit():
        return None
    role: Role = "operator" if parts[0] == "operator" else "viewer"
    expires = int(parts[1])
    token = tokens.token(role)
    if token is None or expires < now_s:
        return None
    return role if hmac.compare_digest(parts[2], _session_mac(token, role, expires)) else None
