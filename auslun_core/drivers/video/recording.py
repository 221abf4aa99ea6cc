"""A recording of the camera stream as the GCS received it: its compressed packets remuxed,
not decoded and encoded again, into an MPEG-TS file (PyAV), up to a size cap.

:class:`TsRecorder` is handed to a :class:`~auslun_core.drivers.video.source.StreamSource`
(:meth:`~auslun_core.drivers.video.source.StreamSource.record`), whose thread gives it every
packet it demuxes.  Decisions where the requirement is silent:

* the file starts at the first key frame received (a file that begins mid-GOP does not decode
  until the next one), and is only created then: a run without video leaves no file;
* the cap counts the MPEG-TS bytes of the packets (each payload plus its PES header, in 188-byte
  TS packets) plus a margin for the tables the muxer repeats; the recording stops before the
  packet that would pass it, and the file so far stays readable (MPEG-TS has no trailer);
* the packets keep their time stamps (the file's start time is the stream's, not zero); after a
  reconnection the new stream's packets go on in the same file where the muxer takes them (a
  packet whose time stamps go back is dropped and counted, :attr:`TsRecorder.dropped`).
"""

from __future__ import annotations

import logging
import math
import threading
from pathlib import Path
from typing import Any

import av

log = logging.getLogger(__name__)

_TS_PACKET = 188
_TS_PAYLOAD = 184
_PES_HEADER = 19  # PES start code, length, flags, PTS and DTS
#: bytes kept free under the cap for the program tables and the muxer's buffer
CAP_MARGIN_BYTES = 64 * 1024


def ts_bytes(payload_bytes: int) -> int:
    """The MPEG-TS bytes one packet of ``payload_bytes`` takes (its PES in 188-byte TS packets)."""
    return math.ceil((payload_bytes + _PES_HEADER) / _TS_PAYLOAD) * _TS_PACKET


class TsRecorder:
    """Remuxes a stream's packets into the MPEG-TS file ``path`` (module docstring).

    Args:
        path: the file (created at the first key frame; replaced if it exists).
        max_bytes: the size cap (> CAP_MARGIN_BYTES).

    Thread-safe: :meth:`packet` runs in the source's thread, :meth:`close` in any.
    """

    def __init__(self, path: Path, max_bytes: int) -> None:
        if not max_bytes > CAP_MARGIN_BYTES:
            raise ValueError(f"max_bytes: must be more than {CAP_MARGIN_BYTES} bytes, got {max_bytes!r}")
        self.path = path
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        self._out: Any = None
        self._ostream: Any = None
        self._closed = False
        self.full = False  # the cap was reached: no more packets
        self.packets = 0
        self.dropped = 0
        self.bytes_estimate = 0

    @property
    def started(self) -> bool:
        with self._lock:
            return self._out is not None

    def packet(self, stream: Any, packet: Any) -> None:
        """One demuxed packet of ``stream`` (PyAV), recorded if it fits (module docstring)."""
        with self._lock:
            if self._closed or self.full:
                return
            if self._out is None:
                if not packet.is_keyframe:
                    return
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._out = av.open(str(self.path), "w", format="mpegts")
                self._ostream = self._out.add_stream_from_template(stream)
                log.info("recording the video into %s (cap %.1f MB)", self.path, self.max_bytes / 1e6)
            size = ts_bytes(packet.size)
            if self.bytes_estimate + size > self.max_bytes - CAP_MARGIN_BYTES:
                self.full = True
                log.warning("video recording %s reached its cap of %.1f MB: the rest of the run is not recorded",
                            self.path, self.max_bytes / 1e6)
                return
            out = av.Packet(bytes(packet))
            out.pts, out.dts, out.time_base = packet.pts, packet.dts, packet.time_base
            out.is_keyframe = packet.is_keyframe
            out.stream = self._ostream
            try:
                self._out.mux(out)
            except (av.error.FFmpegError, ValueError) as exc:  # e.g. time stamps that go back after a reconnect
                self.dropped += 1
                log.debug("video recording %s: packet dropped: %s", self.path, exc)
                return
            self.packets += 1
            self.bytes_estimate += size

    def close(self) -> Path | None:
        """Finish the file; its path (None: no key frame came, no file)."""
        with self._lock:
            self._closed = True
            out, self._out = self._out, None
        if out is None:
            return None
        try:
            out.close()
        except (av.error.FFmpegError, OSError) as exc:
            log.warning("video recording %s: closing failed: %s", self.path, exc)
        log.info("video recording %s closed: %d packets, %d dropped", self.path, self.packets, self.dropped)
        return self.path


__all__ = ["CAP_MARGIN_BYTES", "TsRecorder", "ts_bytes"]
