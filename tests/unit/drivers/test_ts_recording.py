"""The video recording: a stream's packets remuxed into MPEG-TS that ffprobe reads, starting at a
key frame, stopped at its size cap."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import av
import numpy as np
import pytest

from auslun_core.drivers.video.recording import CAP_MARGIN_BYTES, TsRecorder, ts_bytes


def _camera_stream(path: Path, frames: int = 60, gop: int = 10) -> Path:
    """An H.264 MPEG-TS file as a camera would send it (320x180, 10 frames/s, a key frame every ``gop``)."""
    out = av.open(str(path), "w", format="mpegts")
    st = out.add_stream("libx264", rate=10, options={"g": str(gop), "bf": "0", "preset": "ultrafast"})
    st.width, st.height, st.pix_fmt = 320, 180, "yuv420p"
    rng = np.random.default_rng(1)
    for k in range(frames):
        img = np.full((180, 320, 3), (k * 4) % 255, np.uint8)
        img[rng.integers(0, 160):, rng.integers(0, 300):] = 255  # something that moves, so frames differ
        for pkt in st.encode(av.VideoFrame.from_ndarray(img, format="bgr24")):
            out.mux(pkt)
    for pkt in st.encode():
        out.mux(pkt)
    out.close()
    return path


def _feed(src: Path, rec: TsRecorder, skip: int = 0) -> list[Any]:
    """Every video packet of ``src`` to ``rec`` as the stream source gives them (the first ``skip`` left out)."""
    fed = []
    with av.open(str(src)) as c:
        stream = c.streams.video[0]
        for k, pkt in enumerate(c.demux(stream)):
            if pkt.size == 0 or k < skip:
                continue
            rec.packet(stream, pkt)
            fed.append((pkt.pts, pkt.is_keyframe, pkt.size))
    return fed


def _probe(path: Path) -> dict[str, Any]:
    out = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-show_streams", "-show_format", "-of", "json",
                          str(path)], capture_output=True, text=True, timeout=60, check=True)
    doc: dict[str, Any] = json.loads(out.stdout)
    return doc


def test_the_packets_are_remuxed_from_the_first_key_frame_into_mpegts_ffprobe_reads(tmp_path: Path) -> None:
    src = _camera_stream(tmp_path / "camera.ts")
    rec = TsRecorder(tmp_path / "runs" / "r.ts", max_bytes=10_000_000)
    fed = _feed(src, rec, skip=3)  # joined mid-GOP: the first key frame is the 11th frame
    assert rec.close() == tmp_path / "runs" / "r.ts"
    first_key = next(i for i, (_, key, _) in enumerate(fed) if key)
    assert first_key > 0 and rec.packets == len(fed) - first_key and rec.dropped == 0
    doc = _probe(rec.path)
    (v,) = doc["streams"]
    assert v["codec_name"] == "h264" and (v["width"], v["height"]) == (320, 180)
    assert int(v["nb_read_frames"]) == rec.packets  # every recorded packet decodes to its frame
    assert doc["format"]["format_name"] == "mpegts"
    assert float(doc["format"]["duration"]) == pytest.approx(rec.packets / 10, abs=0.15)
    assert rec.path.stat().st_size <= rec.bytes_estimate + CAP_MARGIN_BYTES


def test_the_recording_stops_at_its_cap_and_stays_readable(tmp_path: Path) -> None:
    src = _camera_stream(tmp_path / "camera.ts", frames=120)
    whole = sum(ts_bytes(size) for _, _, size in _feed(src, TsRecorder(tmp_path / "all.ts", 10_000_000)))
    cap = CAP_MARGIN_BYTES + whole // 3
    rec = TsRecorder(tmp_path / "capped.ts", max_bytes=cap)
    fed = _feed(src, rec)
    rec.close()
    assert rec.full and 0 < rec.packets < len(fed)
    assert rec.path.stat().st_size <= cap
    (v,) = _probe(rec.path)["streams"]
    assert int(v["nb_read_frames"]) == rec.packets


def test_no_key_frame_no_file_and_a_cap_too_small_is_refused(tmp_path: Path) -> None:
    rec = TsRecorder(tmp_path / "none.ts", max_bytes=1_000_000)
    assert rec.close() is None and not (tmp_path / "none.ts").exists()
    with pytest.raises(ValueError, match="max_bytes"):
        TsRecorder(tmp_path / "x.ts", max_bytes=CAP_MARGIN_BYTES)
