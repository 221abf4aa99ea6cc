"""Click-to-designate on the MAVLink video link: the GCS's template detector, given a target
template that matches nothing (an operator's wrong picture), cannot find the target; the operator
turns the pod onto it by hand and draws a box on a camera-view frame; the server crops the box
from that frame's pixels, the crop becomes the target's template, and the run is in TRACK_TARGET
on that vessel within 2 s of mission time.

A real ``auslun sim-vehicle`` renders its camera at 1280x720 and streams it (MPEG-TS/UDP with SEI
frame stamps) on loopback; the server runs in FastAPI's test client.  The same box drawn on a
flat patch of sea is refused (422 naming ``box``) and leaves the templates as they were.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient
from support import wait_for

from auslun_core.observation import Identity
from gcs_server.app import create_app
from gcs_server.camera_feed import unpack
from gcs_server.settings import Settings

CASES = Path(__file__).resolve().parents[2] / "auslun_core" / "cases"
VIDEO_SCENARIO = Path(__file__).resolve().parent / "data" / "video_corridor.json"
TARGET_M = (400.0, 0.0)  # video_corridor.json's target (local metres; the UAV over the origin)


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wrong_template() -> bytes:
    """A textured picture of no vessel in the scene: what the detector cannot find."""
    img = np.full((40, 96, 3), 255, np.uint8)
    for i in range(0, 96, 12):
        cv2.rectangle(img, (i, 0), (i + 5, 39), (0, 0, 200), -1)
    cv2.circle(img, (48, 20), 14, (0, 160, 0), -1)
    ok, png = cv2.imencode(".png", img)
    assert ok
    return png.tobytes()


def _frame(ws: Any) -> dict[str, Any]:
    while True:
        msg = ws.receive()
        if msg.get("bytes") is not None:
            header, _ = unpack(msg["bytes"])
            ws.send_text(json.dumps({"ack": header["frame_id"]}))
            return header


@pytest.mark.slow
def test_a_box_drawn_on_the_video_becomes_the_targets_template_and_track(tmp_path: Path) -> None:
    udp, video_port = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_DGRAM)
    tpl = tmp_path / "templates"
    proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", str(VIDEO_SCENARIO),
                             "--seed", "3", "--udp", f"127.0.0.1:{udp}", "--speed", "1", "--video",
                             f"udp://127.0.0.1:{video_port}", "--write-templates", str(tpl), "--duration", "200"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    settings = Settings(data_dir=tmp_path / "var", link="mavlink", mavlink=f"udpin:127.0.0.1:{udp}",
                        video=f"udp://127.0.0.1:{video_port}", viser_port=0, scene=False)
    try:
        with TestClient(create_app(settings)) as c:
            hdr = {"Authorization": f"Bearer {c.app.state.token}"}
            runtime = c.app.state.runtime
            wait_for(lambda: c.get("/api/health").json()["vehicle"]["ready"], 60.0, 0.2, "vehicle ready")
            mission = json.loads((CASES / "corridor.json").read_text())
            mid = c.post("/api/missions", json={"mission": mission}, headers=hdr).json()["id"]
            files = {"file": ("target.png", wrong_template(), "image/png")}
            assert c.put(f"/api/missions/{mid}/templates/target", files=files, headers=hdr).status_code == 200
            files = {"file": ("usv.png", (tpl / "usv.png").read_bytes(), "image/png")}
            assert c.put(f"/api/missions/{mid}/templates/usv", files=files, headers=hdr).status_code == 200
            r = c.post("/api/runs", json={"mission_id": mid}, headers=hdr)
            assert r.status_code == 201, r.text
            rid = r.json()["id"]
            run = runtime.active_run.run
            wait_for(lambda: run.supervisor.mode.value == "SEARCH", 30.0, 0.1, "SEARCH")
            # the operator aims the pod at the target (absolute, body-relative yaw) and zooms in
            att = run.state().uav_attitude_rad
            rng_m = math.hypot(*TARGET_M)
            yaw_rel = math.degrees(math.atan2(TARGET_M[1], TARGET_M[0])) - math.degrees(att[2])
            pitch = math.degrees(math.atan2(7.5, rng_m))
            hfov = 2.0 * math.degrees(math.atan(10.0 / (2 * rng_m * 0.15)))
            r = c.post(f"/api/runs/{rid}/pod", json={"pitch_deg": pitch, "yaw_deg": yaw_rel, "hfov_deg": hfov},
                       headers=hdr)
            assert r.status_code == 200, r.text
            wait_for(lambda: run.supervisor.mode.value == "MANUAL", 10.0, 0.1, "MANUAL")
            def on_target() -> bool:
                pod = run.state().pod
                return (abs(pod.hfov_rad - math.radians(hfov)) < math.radians(0.2)
                        and abs(math.degrees(pod.pitch_rad) - pitch) < 0.3
                        and abs(math.degrees(pod.yaw_rad) - yaw_rel) < 0.3)

            wait_for(on_target, 20.0, 0.1, "the pod on the target")
            with c.websocket_connect("/ws/video?fps=10") as ws:
                before = [_frame(ws) for _ in range(10)]  # aimed at the target: the wrong template finds nothing
                h = before[-1]
                tiny = c.post(f"/api/runs/{rid}/designate", json={"frame_id": h["frame_id"], "identity": "target",
                              "box": {"u": 0.0, "v": 0.0, "width": 0.008, "height": 0.01}}, headers=hdr)
                templates_after_tiny = [t.shape for t in runtime.run_templates[Identity.TARGET]]
                r = c.post(f"/api/runs/{rid}/designate", json={"frame_id": h["frame_id"], "identity": "target",
                           "box": {"u": 0.0, "v": 0.0, "width": 0.2, "height": 0.15}}, headers=hdr)
                assert r.status_code == 200, r.text
                try:
                    wait_for(lambda: run.supervisor.mode.value == "TRACK_TARGET", 10.0, 0.05, "TRACK_TARGET")
                except AssertionError as exc:
                    said = [e for e in run.events if e["kind"] in ("mode", "designation", "template")]
                    raise AssertionError(f"{exc}: {said}; pod {run.state().pod}, aimed {pitch, yaw_rel, hfov}") from exc
                after = [_frame(ws) for _ in range(10)]
            # the track is the designated vessel's: its estimate near the target once the laser ranged it
            try:
                wait_for(lambda: run.summary()["estimator"]["target"]["bearing_range"] >= 3, 30.0, 0.2,
                         "three laser-gated updates of the target track")
            except AssertionError as exc:
                said = [(e["t"], e["kind"], e["reason"]) for e in run.events if e["kind"] not in ("manual",)]
                raise AssertionError(f"{exc}: {said[-12:]}; {run.summary()['estimator']['target']}") from exc
            est = run.state().target
            assert est is not None
            events = [json.loads(x) for x in c.get(f"/api/runs/{rid}/events.jsonl").text.splitlines() if x.strip()]
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=15)
    def targets(frames: list[dict[str, Any]]) -> list[dict[str, Any]]:
        return [b for f in frames for b in (f["boxes"] or []) if b["identity"] == "target" and b["confidence"] >= 0.5]

    assert not targets(before), targets(before)
    assert tiny.status_code == 422, tiny.text
    assert tiny.json()["detail"][0]["loc"][-1] == "box" and "16 px" in tiny.json()["detail"][0]["msg"], tiny.text
    assert templates_after_tiny == [(40, 96, 3)]  # the refused box left the wrong template in place
    assert r.json()["template_px"] == [256, 108], r.json()
    assert targets(after), [f["boxes"] for f in after]
    template = next(e for e in events if e["kind"] == "template")
    assert template["identity"] == "target" and template["frame_id"] == h["frame_id"], template
    entered = next(e for e in events if e["kind"] == "mode" and e.get("to") == "TRACK_TARGET")
    assert entered["trigger"] == "target_designated", entered
    took_s = entered["t_s"] - h["t_s"]
    print(f"\nvideo link: box on frame {h['frame_id']} (t = {h['t_s']:.2f} s) -> TRACK_TARGET at "
          f"{entered['t_s']:.2f} s: {took_s:.2f} s of mission time; target estimate "
          f"({est.position_m[0]:.1f}, {est.position_m[1]:.1f}) m")
    assert 0.0 <= took_s < 2.0, took_s
    assert math.hypot(est.position_m[0] - TARGET_M[0], est.position_m[1] - TARGET_M[1]) < 20.0, (est, err[-500:])
