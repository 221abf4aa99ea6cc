"""``auslun serve``: the GCS server (uvicorn) on the embedded simulator or MAVLink."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from gcs_server.app import create_app
    from gcs_server.settings import Settings, SettingsError

    try:
        settings = Settings.from_env(host=args.host, port=args.port, data_dir=Path(args.data_dir) if args.data_dir
                                     else None, link=args.link, speed=args.speed, viser_port=args.viser_port)
    except SettingsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    app = create_app(settings)
    url = f"http://{settings.host}:{settings.port}/"
    print(f"AUSLUN GCS on {url}  (API docs {url}docs, link {settings.link}, speed x{settings.speed:g})", flush=True)
    if app.state.token_created:
        print(f"operator token (shown once, kept in {settings.data_dir / 'token'}): {app.state.token}", flush=True)
    else:
        print(f"operator token: in {settings.data_dir / 'token'}", flush=True)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning")
    return 0


def add_parsers(sub: Any) -> None:
    s = sub.add_parser("serve", help="start the ground-control station server",
                       description="Start the GCS: REST API, live state stream and operator console.")
    s.add_argument("--host", help="bind address (default 127.0.0.1, AUSLUN_HOST)")
    s.add_argument("--port", type=int, help="HTTP port (default 8000, AUSLUN_PORT)")
    s.add_argument("--viser-port", type=int, help="viser scene port on loopback (default 8080, AUSLUN_VISER_PORT)")
    s.add_argument("--data-dir", help="data directory (default ./var, AUSLUN_DATA_DIR)")
    s.add_argument("--link", choices=["sim", "mavlink"], help="vehicle link (default sim, AUSLUN_LINK)")
    s.add_argument("--speed", type=float, help="simulated time per wall second (default 1)")
    s.set_defaults(func=cmd_serve)
