"""``auslun serve``: the GCS server (uvicorn) on the embedded simulator or MAVLink.  Part of the
command-line edge (prints, exit code 2 with a message naming the setting)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from auslun_core.cli.common import emit

log = logging.getLogger(__name__)


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from gcs_server.app import create_app
    from gcs_server.settings import Settings, SettingsError

    try:
        settings = Settings.from_env(host=args.host, port=args.port, data_dir=Path(args.data_dir) if args.data_dir
                                     else None, link=args.link, speed=args.speed, viser_port=args.viser_port,
                                     mavlink=args.mavlink, video=args.video, lens=args.lens,
                                     mavlink_id=args.mavlink_id,
                                     mavlink_key=Path(args.mavlink_key) if args.mavlink_key else None,
                                     video_view_fps=args.video_view_fps,
                                     video_view_scale=args.video_view_scale,
                                     record_video_fps=args.record_video_fps,
                                     record_video_mb=args.record_video_mb,
                                     tls_cert=Path(args.tls_cert) if args.tls_cert else None,
                                     tls_key=Path(args.tls_key) if args.tls_key else None,
                                     insecure_http=args.insecure_http, require_token=args.require_token)
        app = create_app(settings)
    except SettingsError as exc:
        # before anything is bound: a non-loopback host without TLS ends here, with code 2
        emit(f"error: {exc}", err=True)
        return 2
    warning = settings.insecure_warning()
    if warning is not None:
        log.warning("%s", warning)
        emit(f"\n{'!' * 78}\n{warning}\n{'!' * 78}\n", err=True, flush=True)
    host = f"[{settings.host}]" if ":" in settings.host else settings.host
    url = f"{'https' if settings.tls else 'http'}://{host}:{settings.port}/"
    link = settings.link if settings.link == "sim" else f"mavlink {settings.mavlink}"
    if settings.link == "mavlink" and settings.video:
        link += f", video {settings.video}"
    if settings.link == "mavlink":
        key = settings.signing_key()
        link += (f", MAVLink signing on ({key.describe()} from {settings.mavlink_key})" if key is not None
                 else ", MAVLink UNSIGNED: anyone on the link may command (--mavlink-key FILE to sign)")
    emit(f"AUSLUN GCS on {url}  (API docs {url}docs, 3D scene {url}viser/, link {link}, "
          f"speed x{settings.speed:g})", flush=True)
    for role, name, token in (("operator", "token", app.state.token), ("viewer", "viewer-token",
                                                                         app.state.viewer_token)):
        if role in app.state.tokens_created:
            emit(f"{role} token (shown once, kept in {settings.data_dir / name}): {token}", flush=True)
        else:
            emit(f"{role} token: in {settings.data_dir / name}", flush=True)
    emit("access: " + ("every read, stream and the 3D scene need a token (operator or viewer)"
                       if settings.reads_need_token else "reads open on loopback") + "; commands need the operator "
         "token", flush=True)
    tls: dict[str, Any] = ({"ssl_certfile": str(settings.tls_cert), "ssl_keyfile": str(settings.tls_key)}
                           if settings.tls else {})
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning", **tls)
    return 0


def add_parsers(sub: Any) -> None:
    """Register ``auslun serve`` (its benchmark is in :mod:`auslun_core.cli.bench.serve`)."""
    s = sub.add_parser("serve", help="start the ground-control station server",
                       description="Start the GCS: REST API, live state stream and operator console.")
    s.add_argument("--host", help="bind address (default 127.0.0.1, AUSLUN_HOST); any address but loopback "
                                  "needs --tls-cert and --tls-key (or --insecure-http), and a token for every read")
    s.add_argument("--port", type=int, help="HTTP port (default 8000, AUSLUN_PORT)")
    s.add_argument("--viser-port", type=int, help="viser scene port on loopback (default 8080, AUSLUN_VISER_PORT)")
    s.add_argument("--data-dir", help="data directory (default ./var, AUSLUN_DATA_DIR)")
    s.add_argument("--link", choices=["sim", "mavlink"], help="vehicle link (default sim, AUSLUN_LINK)")
    s.add_argument("--mavlink", metavar="CONNECTION",
                   help="with --link mavlink: pymavlink connection string (default udpin:127.0.0.1:14550, "
                        "AUSLUN_MAVLINK); e.g. udpin:127.0.0.1:14550 to listen for `auslun sim-vehicle`")
    s.add_argument("--video", metavar="URI|auto",
                   help="with --link mavlink: run the template detector on this H.264/H.265 stream (AUSLUN_VIDEO): "
                        "udp://HOST:PORT (MPEG-TS, listened on), rtp://HOST:PORT or FILE.sdp (RTP), "
                        "rtsp://HOST:PORT/PATH, or auto (the URI from the camera's VIDEO_STREAM_INFORMATION); "
                        "without it the camera's onboard detections are used")
    s.add_argument("--mavlink-id", metavar="SYSID/COMPID",
                   help="with --link mavlink: our MAVLink address (default 250/190, AUSLUN_MAVLINK_ID), apart from "
                        "QGroundControl's 255/190 and MAVProxy's 255/230 behind a router")
    s.add_argument("--mavlink-key", metavar="FILE",
                   help="with --link mavlink: sign every MAVLink message with this MAVLink 2 key and drop (and count) "
                        "what arrives unsigned, badly signed or replayed (AUSLUN_MAVLINK_KEY). FILE holds 32 raw "
                        "bytes, 64 hex digits, or one passphrase line (the key is its SHA-256, as MAVProxy's "
                        "`signing setup PASSPHRASE`)")
    s.add_argument("--lens", help="with --link mavlink: the zoom lens where the camera refuses an HFOV (ArduPilot "
                                  "zooms by RANGE): pod (default, the paper's pod), siyi_a8_mini, siyi_zr10 or "
                                  "siyi_zr30 (AUSLUN_LENS)")
    s.add_argument("--record-video-mb", type=float, metavar="MB",
                   help="with --link mavlink and --video: each run's video is kept as DATA/runs/RUN.ts (MPEG-TS, "
                        "remuxed as received) up to this size (default 500, AUSLUN_RECORD_VIDEO_MB; 0: not kept)")
    s.add_argument("--speed", type=float, help="with --link sim: simulated time per wall second (default 1)")
    s.add_argument("--video-view-fps", type=float, metavar="FPS",
                   help="the camera view's highest frame rate on /ws/video (default 10, AUSLUN_VIDEO_VIEW_FPS); "
                        "frames are made only while a console shows them")
    s.add_argument("--video-view-scale", type=float, metavar="S",
                   help="with --link sim: the camera view is drawn at this fraction of 1280x720 and scaled up "
                        "(default 0.5, a quarter of the full render's CPU; 1: full detail; AUSLUN_VIDEO_VIEW_SCALE)")
    s.add_argument("--record-video-fps", type=float, metavar="FPS",
                   help="camera-view frames recorded per mission second for the replay while a run is active, "
                        "whether or not a console shows them, never more per wall second (default 2, 0: none; "
                        "640 px wide JPEGs of about 20 kB; on the simulator each is a render of about 25-30 ms "
                        "of CPU; AUSLUN_RECORD_VIDEO_FPS)")
    s.add_argument("--tls-cert", metavar="FILE", help="serve HTTPS and WSS with this PEM certificate (with "
                                                      "--tls-key; `auslun cert` makes a self-signed pair; "
                                                      "AUSLUN_TLS_CERT)")
    s.add_argument("--tls-key", metavar="FILE", help="the certificate's PEM private key (AUSLUN_TLS_KEY)")
    s.add_argument("--insecure-http", action="store_true", default=None,
                   help="serve plain HTTP on a non-loopback address anyway (logged loudly: tokens and commands "
                        "cross the network in clear; AUSLUN_INSECURE_HTTP=1)")
    s.add_argument("--require-token", action="store_true", default=None,
                   help="every read, stream and the 3D scene need a token even on loopback, as off loopback: "
                        "behind a reverse proxy or SSH tunnel on this machine every client looks local "
                        "(AUSLUN_REQUIRE_TOKEN=1)")
    s.set_defaults(func=cmd_serve)
