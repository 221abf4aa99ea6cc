"""The whole GCS application under a real uvicorn on a free loopback port, in a thread (its
lifespan on: store, runtime, streams, the 3D scene), for tests that need real handshakes, real
client addresses or TLS."""

from __future__ import annotations

import socket
import ssl
import threading
import time
from pathlib import Path
from typing import Any

import uvicorn

from gcs_server.app import create_app
from gcs_server.settings import Settings


class LiveServer:
    """``with LiveServer(settings) as srv``: ``srv.url`` (``http://127.0.0.1:PORT``), ``srv.ws``
    (``ws://...``), ``srv.app``; ``ssl_files`` (cert, key) serves HTTPS and WSS.  The port is
    the settings' (0: a free one, chosen by binding first)."""

    def __init__(self, settings: Settings, ssl_files: tuple[Path, Path] | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", settings.port))
        self.port: int = self.sock.getsockname()[1]
        self.app = create_app(settings)
        kw: dict[str, Any] = {}
        if ssl_files is not None:
            kw = {"ssl_certfile": str(ssl_files[0]), "ssl_keyfile": str(ssl_files[1])}
        config = uvicorn.Config(self.app, log_level="warning", timeout_graceful_shutdown=2, **kw)
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        scheme = "https" if ssl_files is not None else "http"
        self.url = f"{scheme}://127.0.0.1:{self.port}"
        self.ws = f"{'wss' if ssl_files is not None else 'ws'}://127.0.0.1:{self.port}"

    @property
    def data_dir(self) -> Path:
        d: Path = self.app.state.settings.data_dir
        return d

    def token(self, name: str = "token") -> str:
        """The token now in the data directory's ``name`` file (``token``, ``viewer-token``)."""
        return (self.data_dir / name).read_text().strip()

    def __enter__(self) -> LiveServer:
        self.thread.start()
        t0 = time.monotonic()
        while not self.server.started:
            assert time.monotonic() - t0 < 20 and self.thread.is_alive(), "uvicorn did not start"
            time.sleep(0.01)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(15)
        self.sock.close()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def client_context(ca_pem: Path) -> ssl.SSLContext:
    """A TLS client context that trusts ``ca_pem`` only (hostnames checked)."""
    return ssl.create_default_context(cafile=str(ca_pem))
