"""What the browser tests (tests/e2e) share: loopback ports, the ``auslun`` command of this
interpreter, a JSON GET on loopback, axe-core loaded into a page, the browser stack's check and
a served ``auslun serve``.

The console is served with a Content-Security-Policy without ``'unsafe-eval'``: Playwright's
``page.wait_for_function`` must be given a function (``"() => window.auslun.state.tokenOk"``),
since it evaluates a bare expression with ``eval`` in the page once it has to poll, which the
policy refuses; ``page.evaluate`` takes either."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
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


ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run", "--disable-sync"]
VENDOR_FILES = (ROOT / "web/vendor/leaflet/leaflet.js", ROOT / "web/vendor/leaflet-geoman/leaflet-geoman.js")
AXE = ROOT / "web" / "node_modules" / "axe-core" / "axe.min.js"


def require_browser_stack(axe: bool = False) -> None:
    """Fail (not skip) with what to do when a piece of the browser test is missing."""
    import pytest

    problems = []
    if not (CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)):
        problems.append(f"{CHROMIUM} is missing: run `make browser-deps` (as root: apt-get install -y chromium); "
                        "never `playwright install`")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problems.append(f"the Python package `playwright` is missing from {sys.executable}: "
                        "`pip install playwright` (part of `make test`)")
    for f in (*VENDOR_FILES, *((AXE,) if axe else ())):
        if not f.is_file():
            problems.append(f"{f.relative_to(ROOT)} is missing: run `make web-vendor` (npm ci + copy into web/vendor/)")
    if problems:
        pytest.fail("browser end-to-end test cannot run:\n  - " + "\n  - ".join(problems), pytrace=False)


@contextlib.contextmanager
def served(tmp_path: Path, *args: str, data_dir: Path | None = None) -> Iterator[dict[str, Any]]:
    """A real ``auslun serve`` on free loopback ports (``args``: more flags, e.g. ``--speed 20``),
    its data in ``data_dir`` (default ``tmp_path/data``), its output in ``tmp_path/serve.log``;
    yields ``url``, ``token``, ``log``, ``data_dir``, ``pid`` once ``/api/health`` answers, and
    stops it afterwards."""
    import pytest

    port = free_port()
    data_dir = data_dir or tmp_path / "data"
    log_path = tmp_path / "serve.log"
    env = dict(os.environ, AUSLUN_VISER_PORT=str(free_port()))
    with open(log_path, "a") as log:
        proc = subprocess.Popen([*auslun_command(), "serve", "--host", "127.0.0.1", "--port", str(port),
                                 "--data-dir", str(data_dir), *args],
                                stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path, env=env)
    base = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 30
        while True:
            if proc.poll() is not None:
                pytest.fail(f"`auslun serve` exited with {proc.returncode}:\n{log_path.read_text()}", pytrace=False)
            try:
                if get_json(base + "api/health").get("status") == "ok":
                    break
            except (OSError, ValueError):
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"`auslun serve` did not answer /api/health in 30 s:\n{log_path.read_text()}",
                            pytrace=False)
            time.sleep(0.1)
        token = (data_dir / "token").read_text().strip()
        assert token, "empty token file"
        yield {"url": base, "token": token, "log": log_path, "data_dir": data_dir, "pid": proc.pid}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def inject_axe(page: Any, axe_js: Path) -> None:
    """Load axe-core into ``page``.  Not as a ``<script>`` tag: the console's
    Content-Security-Policy (``script-src 'self'``) refuses an inline script, as it should; an
    evaluation through the browser's DevTools protocol is not subject to it."""
    page.evaluate(axe_js.read_text() + "\n;0")
