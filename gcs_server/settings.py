"""Server settings: environment variables with defaults, overridden by command-line options.

| variable | default |
|---|---|
| AUSLUN_HOST | 127.0.0.1 |
| AUSLUN_PORT | 8000 |
| AUSLUN_VISER_PORT | 8080 (loopback only; proxied under /viser/) |
| AUSLUN_DATA_DIR | ./var |
| AUSLUN_LINK | sim (or mavlink) |
| AUSLUN_MAVLINK | udpin:127.0.0.1:14550 (pymavlink connection string; with link mavlink) |
| AUSLUN_VIDEO | none (udp://127.0.0.1:5600, rtp://.., FILE.sdp, rtsp://.. or auto: detect on this video) |
| AUSLUN_MAVLINK_ID | 250/190 (our MAVLink system/component id; not QGC's 255/190 nor MAVProxy's 255/230) |
| AUSLUN_MAVLINK_KEY | none (with link mavlink: a MAVLink 2 signing key file: 32 bytes, 64 hex or a passphrase) |
| AUSLUN_LENS | pod (the zoom lens where the camera refuses an HFOV: the paper's pod, or siyi_a8_mini, ...) |
| AUSLUN_RECORD_VIDEO_MB | 500 (with link mavlink and video: each run's MPEG-TS recording stops at this size; 0: none) |
| AUSLUN_SPEED | 1.0 (simulated time per wall second) |
| AUSLUN_STATE_RATE_HZ | 10 |
| AUSLUN_VIDEO_VIEW_FPS | 10 (the camera view's highest frame rate, /ws/video) |
| AUSLUN_VIDEO_VIEW_SCALE | 0.5 (with link sim: the camera view drawn at this fraction of 1280x720, scaled up) |
| AUSLUN_RECORD_VIDEO_FPS | 2 (camera-view frames recorded per second for the replay, 0: none; see below) |
| AUSLUN_TLS_CERT, AUSLUN_TLS_KEY | none (serve HTTPS with this PEM certificate and key: `auslun cert` makes them) |
| AUSLUN_INSECURE_HTTP | 0 (1: serve plain HTTP on a non-loopback address anyway, loudly logged) |
| AUSLUN_REQUIRE_TOKEN | 0 (1: every read needs a token as off loopback, even bound to loopback; see below) |

Access (:mod:`gcs_server.access`): bound to a loopback address (``127.0.0.0/8``, ``::1``,
``localhost``) the reads, the state stream, the camera view and the 3D scene are open, as only
this machine reaches them; bound to any other address (``0.0.0.0`` included) each of them needs
the operator's or the viewer's token (:attr:`Settings.reads_need_token`), and the server must
speak TLS (``tls_cert`` and ``tls_key``) unless ``insecure_http`` says otherwise: the check is
:meth:`Settings.__post_init__`'s, so ``auslun serve`` exits with code 2 naming ``host`` before it
binds anything.  ``require_token``: the off-loopback rules on a loopback address, for a server
behind a reverse proxy or an SSH tunnel on this machine (every client then comes from
loopback), and how the tests check those rules without binding a LAN address.

``record_video_fps``: while a run is active the camera feed records its frames (640 px wide, JPEG
quality 70: about 20 kB each) for the replay (:class:`gcs_server.camera_feed.FrameRecorder`),
whether or not a console shows the camera view, at this many frames per mission second and never
more than this many per wall second (at ``--speed`` S > 1: a frame every S / fps mission
seconds).  On the simulator each recorded frame is a render (about 25-30 ms of CPU at the default
``video_view_scale`` on a 2-core AMD EPYC: 5-6 % of a core at 2 frames/s).
"""

from __future__ import annotations

import ipaddress
import os
import socket
import ssl
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from auslun_core.drivers.mavlink.signing import SigningKey


class SettingsError(ValueError):
    """A setting with a bad value (names the setting)."""


def is_loopback_host(host: str) -> bool:
    """Whether binding ``host`` listens on loopback only: a loopback IP (``127.0.0.0/8``,
    ``::1``), ``localhost`` (or ``*.localhost``), or a name every address of which is loopback.
    Decision: a name that does not resolve counts as not loopback (the stricter rule), and so do
    ``0.0.0.0``, ``::`` and the empty host (every interface)."""
    h = host.strip().strip("[]").lower()
    if not h:
        return False
    if h == "localhost" or h.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(h, None)
    except (OSError, UnicodeError):
        return False
    addrs = {str(info[4][0]).split("%")[0] for info in infos}
    return bool(addrs) and all(ipaddress.ip_address(a).is_loopback for a in addrs)


def _flag(text: str) -> bool:
    v = text.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off", ""):
        return False
    raise ValueError(text)


@dataclass(frozen=True)
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    viser_port: int = 8080
    data_dir: Path = Path("./var")
    link: str = "sim"
    mavlink: str = "udpin:127.0.0.1:14550"
    video: str | None = None
    mavlink_id: str = "250/190"
    mavlink_key: Path | None = None
    lens: str = "pod"
    record_video_mb: float = 500.0
    speed: float = 1.0
    state_rate_hz: float = 10.0
    video_view_fps: float = 10.0
    video_view_scale: float = 0.5
    record_video_fps: float = 2.0
    scene: bool = True
    tls_cert: Path | None = None
    tls_key: Path | None = None
    insecure_http: bool = False
    require_token: bool = False
    #: whether ``host`` is loopback, found once (a host name may need a DNS look-up)
    _loopback: bool = field(init=False, repr=False, compare=False, default=True)

    def __post_init__(self) -> None:
        if self.link not in ("sim", "mavlink"):
            raise SettingsError(f"link: must be 'sim' or 'mavlink', got {self.link!r}")
        if not self.mavlink.strip() or ":" not in self.mavlink:
            raise SettingsError(f"mavlink: expected a pymavlink connection string like udpin:127.0.0.1:14550, "
                                f"got {self.mavlink!r}")
        if self.video is not None and self.video != "auto":
            from auslun_core.drivers.video.uri import parse_stream_uri

            try:
                parse_stream_uri(self.video)
            except ValueError as exc:
                raise SettingsError(f"video: {exc}") from exc
        self.mavlink_ids()  # raises naming the setting
        self.signing_key()
        if self.lens != "pod":
            from auslun_core.lens import load_lenses

            names = sorted(load_lenses())
            if self.lens not in names:
                raise SettingsError(f"lens: must be 'pod' or one of {', '.join(names)}, got {self.lens!r}")
        if not 0 < self.port < 65536:
            raise SettingsError(f"port: must be 1..65535, got {self.port}")
        if not 0 <= self.viser_port < 65536:
            raise SettingsError(f"viser_port: must be 0..65535, got {self.viser_port}")
        if not 0 <= self.record_video_mb <= 1e6:
            raise SettingsError(f"record_video_mb: must be 0 (no recording) to 1000000 MB, got {self.record_video_mb}")
        if 0 < self.record_video_mb < 0.1:
            raise SettingsError(f"record_video_mb: at least 0.1 MB (or 0: no recording), got {self.record_video_mb}")
        if not self.speed > 0:
            raise SettingsError(f"speed: must be > 0, got {self.speed}")
        if not 0 < self.state_rate_hz <= 100:
            raise SettingsError(f"state_rate_hz: must be in (0, 100], got {self.state_rate_hz}")
        if not 0 < self.video_view_fps <= 30:
            raise SettingsError(f"video_view_fps: must be in (0, 30], got {self.video_view_fps}")
        if not 0.25 <= self.video_view_scale <= 1:
            raise SettingsError(f"video_view_scale: must be in [0.25, 1], got {self.video_view_scale}")
        if not 0 <= self.record_video_fps <= 10:
            raise SettingsError(f"record_video_fps: must be in [0, 10] (0: no frames recorded), "
                                f"got {self.record_video_fps}")
        self._check_tls()
        object.__setattr__(self, "_loopback", is_loopback_host(self.host))
        if not self.tls and not self.insecure_http and not self._loopback:
            raise SettingsError(f"host: {self.host!r} is not a loopback address, and off loopback the server "
                                "speaks TLS: give --tls-cert FILE --tls-key FILE (`auslun cert` makes a "
                                "self-signed pair), or --insecure-http to serve plain HTTP anyway (tokens and "
                                "commands then cross the network readable by anyone on it)")

    def _check_tls(self) -> None:
        if (self.tls_cert is None) != (self.tls_key is None):
            given, lacking = ("tls_cert", "tls_key") if self.tls_key is None else ("tls_key", "tls_cert")
            raise SettingsError(f"{lacking} (--{lacking.replace('_', '-')}): needed with {given}")
        if self.tls_cert is None or self.tls_key is None:
            return
        for name, path in (("tls_cert", self.tls_cert), ("tls_key", self.tls_key)):
            if not path.is_file():
                raise SettingsError(f"{name} (--{name.replace('_', '-')}): no file {path}")
        try:
            ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER).load_cert_chain(self.tls_cert, self.tls_key)
        except (ssl.SSLError, OSError, ValueError) as exc:
            raise SettingsError(f"tls_cert, tls_key (--tls-cert, --tls-key): {self.tls_cert} and {self.tls_key} "
                                f"are not a PEM certificate and its private key: {exc}") from exc

    @property
    def tls(self) -> bool:
        """Whether the server speaks HTTPS (and WSS)."""
        return self.tls_cert is not None and self.tls_key is not None

    @property
    def loopback(self) -> bool:
        """Whether the server is bound to loopback only."""
        return self._loopback

    @property
    def reads_need_token(self) -> bool:
        """Whether reads, the streams and the 3D scene need a token: off loopback, or with
        ``require_token``."""
        return self.require_token or not self.loopback

    def insecure_warning(self) -> str | None:
        """The warning to log loudly when the server speaks plain HTTP off loopback
        (``insecure_http``), else None."""
        if self.tls or self.loopback:
            return None
        return (f"INSECURE: plain HTTP on {self.host}:{self.port}, beyond loopback (--insecure-http): the tokens, "
                "the session cookies and every command cross the network readable and alterable by anyone on it. "
                "Use --tls-cert FILE --tls-key FILE (`auslun cert` makes them).")

    def mavlink_ids(self) -> tuple[int, int]:
        """``mavlink_id`` as (sysid, compid)."""
        sys_s, sep, comp_s = self.mavlink_id.partition("/")
        if not (sep and sys_s.isdigit() and comp_s.isdigit() and 1 <= int(sys_s) <= 255 and 1 <= int(comp_s) <= 255):
            raise SettingsError(f"mavlink_id: expected SYSID/COMPID, each 1-255, got {self.mavlink_id!r}")
        return int(sys_s), int(comp_s)

    def signing_key(self) -> SigningKey | None:
        """The MAVLink signing key of ``mavlink_key``, None without one (read from the file at
        each call: pymavlink is loaded only when there is a key)."""
        if self.mavlink_key is None:
            return None
        from auslun_core.drivers.mavlink.signing import load_key

        try:
            return load_key(self.mavlink_key)
        except ValueError as exc:
            raise SettingsError(f"mavlink_key (--mavlink-key, AUSLUN_MAVLINK_KEY): {exc}") from exc

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None, **overrides: Any) -> Settings:
        env = os.environ if env is None else env
        vals: dict[str, Any] = {}
        conv: dict[str, tuple[str, Callable[[str], Any]]] = {
                "AUSLUN_HOST": ("host", str), "AUSLUN_PORT": ("port", int), "AUSLUN_VISER_PORT": ("viser_port", int),
                "AUSLUN_DATA_DIR": ("data_dir", Path), "AUSLUN_LINK": ("link", str),
                "AUSLUN_MAVLINK": ("mavlink", str), "AUSLUN_VIDEO": ("video", str), "AUSLUN_LENS": ("lens", str),
                "AUSLUN_MAVLINK_ID": ("mavlink_id", str), "AUSLUN_MAVLINK_KEY": ("mavlink_key", Path),
                "AUSLUN_RECORD_VIDEO_MB": ("record_video_mb", float),
                "AUSLUN_SPEED": ("speed", float), "AUSLUN_STATE_RATE_HZ": ("state_rate_hz", float),
                "AUSLUN_VIDEO_VIEW_FPS": ("video_view_fps", float),
                "AUSLUN_VIDEO_VIEW_SCALE": ("video_view_scale", float),
                "AUSLUN_RECORD_VIDEO_FPS": ("record_video_fps", float),
                "AUSLUN_TLS_CERT": ("tls_cert", Path), "AUSLUN_TLS_KEY": ("tls_key", Path),
                "AUSLUN_INSECURE_HTTP": ("insecure_http", _flag), "AUSLUN_REQUIRE_TOKEN": ("require_token", _flag)}
        for var, (name, typ) in conv.items():
            if var in env:
                try:
                    vals[name] = typ(env[var])
                except ValueError as exc:
                    kind = "0 or 1" if typ is _flag else getattr(typ, "__name__", str(typ))
                    raise SettingsError(f"{var}: cannot read {env[var]!r} as {kind}") from exc
        # one construction of the merged values: the checks that tie settings together (a
        # non-loopback host and TLS) see the command line's options and the environment's at once
        vals.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**vals)
