"""What the browser tests (tests/e2e) share: loopback ports, the ``auslun`` command of this
interpreter, a JSON GET on loopback, axe-core loaded into a page.

The console is served with a Content-Security-Policy without ``'unsafe-eval'``: Playwright's
``page.wait_for_function`` must be given a function (``"() => window.auslun.state.tokenOk"``),
since it evaluates a bare expression with ``eval`` in the page once it has to poll, which the
policy refuses; ``page.evaluate`` takes either."""

from __future__ import annotations

import json
import socket
import sys
import urllib.request
from pathlib import Path
from typing import Any


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def auslun_command() -> list[str]:
    """The ``auslun`` console script beside this interpreter (or the module run by it)."""
    script = Path(sys.executable).with_name("auslun")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from auslun_core.cli import main; sys.exit(main())"]


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=2) as resp:  # noqa: S310 - loopback only
        return json.loads(resp.read())


def inject_axe(page: Any, axe_js: Path) -> None:
    """Load axe-core into ``page``.  Not as a ``<script>`` tag: the console's
    Content-Security-Policy (``script-src 'self'``) refuses an inline script, as it should; an
    evaluation through the browser's DevTools protocol is not subject to it."""
    page.evaluate(axe_js.read_text() + "\n;0")
