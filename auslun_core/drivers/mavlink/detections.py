"""Onboard detections over MAVLink: the camera's own detector output as DEBUG_FLOAT_ARRAY
``auslun_det`` (format in ``docs/mavlink.md``, section "Onboard detections"), its encoder for
the vehicle side and :class:`MavlinkDetector`, the GCS-side DetectorDriver."""

from __future__ import annotations

import logging
import math
import threading
from typing import Any

from auslun_core.drivers.mavlink.link import LinkClock, MavlinkLink, message_name
from auslun_core.observation import Detection, Identity

log = logging.getLogger(__name__)


DETECTIONS_NAME = "auslun_det"
MAX_DETECTIONS_PER_MESSAGE = 9
_DETECTION_FIELDS = 6
_IDENTITY_CODES = {Identity.TARGET: 0, Identity.USV: 1, Identity.OTHER: 2}
_CODE_IDENTITIES = {v: k for k, v in _IDENTITY_CODES.items()}


#: where the camera's frame counter goes in the 58 floats (``array_id`` is the array's instance: 0)
FRAME_COUNTER_INDEX = 57


def encode_detections(dets: tuple[Detection, ...] | list[Detection], frame_counter: int = 0) -> list[float]:
    """The 58 floats of a DEBUG_FLOAT_ARRAY ``auslun_det`` (the most confident nine if more), the
    camera's frame counter (mod 2^24, exact in a float32) in the last."""
    keep = sorted(dets, key=lambda d: -d.confidence)[:MAX_DETECTIONS_PER_MESSAGE]
    data = [float(len(keep))]
    for d in keep:
        data += [float(_IDENTITY_CODES[d.identity]), d.confidence, d.u, d.v, d.width, 0.0]
    data += [0.0] * (58 - len(data))
    data[FRAME_COUNTER_INDEX] = float(frame_counter % (1 << 24))
    return data


def decode_detections(data: Any) -> tuple[Detection, ...]:
    """Detections from a DEBUG_FLOAT_ARRAY ``auslun_det`` payload.

    Raises:
        ValueError: a count or record that is out of range (the whole message is dropped).
    """
    vals = [float(x) for x in data]
    if not vals or not math.isfinite(vals[0]) or vals[0] != int(vals[0]) \
            or not 0 <= vals[0] <= MAX_DETECTIONS_PER_MESSAGE:
        raise ValueError(f"data[0]: detection count must be an integer 0-{MAX_DETECTIONS_PER_MESSAGE}, "
                         f"got {vals[0] if vals else None!r}")
    out = []
    for i in range(int(vals[0])):
        code, conf, u, v, width, _ = vals[1 + i * _DETECTION_FIELDS:1 + (i + 1) * _DETECTION_FIELDS]
        if code not in _CODE_IDENTITIES:
            raise ValueError(f"data[{1 + i * _DETECTION_FIELDS}]: identity code must be 0, 1 or 2, got {code!r}")
        if not (0.0 <= conf <= 1.0 and math.isfinite(u) and math.isfinite(v) and 0.0 < width <= 1.0):
            raise ValueError(f"detection {i}: confidence, centre or width out of range")
        out.append(Detection(_CODE_IDENTITIES[int(code)], conf, u, v, width))
    return tuple(out)


class MavlinkDetector:
    """The camera's onboard detections (DEBUG_FLOAT_ARRAY ``auslun_det``, see ``docs/mavlink.md``).

    :meth:`detections` returns the latest frame; before the first message, an empty frame at
    the link clock.  Malformed messages are dropped and counted in :attr:`rejected`.
    """

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link
        self._clock = LinkClock(link)
        self._lock = threading.Lock()
        self._frame: tuple[float, tuple[Detection, ...]] | None = None
        self.frames = 0
        self.rejected = 0
        link.add_handler(self._on_msg)

    def detections(self) -> tuple[float, tuple[Detection, ...]]:
        with self._lock:
            frame = self._frame
        if frame is None:
            return self._clock.stamp(), ()
        return self._clock.stamp(frame[0]), frame[1]

    def _on_msg(self, msg: Any) -> None:
        if msg.get_type() != "DEBUG_FLOAT_ARRAY" or message_name(msg) != DETECTIONS_NAME:
            return
        if not self._link.from_uav(msg):
            return
        try:
            dets = decode_detections(msg.data)
        except ValueError as exc:
            self.rejected += 1
            log.debug("detections dropped: %s", exc)
            return
        with self._lock:
            self._frame = (msg.time_usec / 1e6, dets)
            self.frames += 1


__all__ = ["DETECTIONS_NAME", "MAX_DETECTIONS_PER_MESSAGE", "MavlinkDetector", "decode_detections", "encode_detections"]
