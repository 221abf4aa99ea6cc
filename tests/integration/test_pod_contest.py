"""A second GCS (QGroundControl's 255/190) on the same vehicle: every attempt on our pod is a
notice within a second, the ones that change it are a pod fault until our command holds again,
and the operator takes the gimbal back.  The vehicle is the simulated one on loopback; its
answers to the other GCS reach our link as they do behind a router."""

from __future__ import annotations

import math
import time
from typing import Any

from support import until
from support_mavlink import STILL, connected, sim_world

from auslun_core.drivers.mavlink import mavlink
from auslun_core.observation import PodCommand
from auslun_core.sim.world import WorldParams

DEG = math.pi / 180


class _Notices:
    """The pod's notices as they come; :meth:`wait` takes the first contest about ``what``."""

    def __init__(self, pod: Any) -> None:
        self.pod = pod
        self.seen: list[dict[str, Any]] = []

    def wait(self, what: str, since: float, timeout_s: float = 1.0) -> tuple[dict[str, Any] | None, float]:
        """(the notice, wall seconds from ``since``) within ``timeout_s`` of ``since``."""
        while True:
            self.seen += self.pod.take_notices()
            hit = next((n for n in self.seen if n["what"] == what and n["contest"]), None)
            if hit is not None:
                self.seen.remove(hit)
                return hit, time.monotonic() - since
            if time.monotonic() - since > timeout_s:
                return None, timeout_s
            time.sleep(0.01)


def test_every_attempt_of_a_second_gcs_is_noticed_within_a_second_and_the_gimbal_is_taken_back() -> None:
    from pymavlink import mavutil  # after our link module chose MAVLink 2 and the dialect

    world = sim_world(params=WorldParams(**STILL))
    with connected(world, speed=5.0) as (link, vehicle, d):
        pod: Any = d.pod
        cmd = PodCommand(-5 * DEG, 30 * DEG, 48 * DEG, 60 * DEG)
        pod.command(cmd)
        assert until(lambda: pod.zoom.settled and pod.feedback()[1].settled, 10.0), pod.feedback()
        time.sleep(0.3)
        pod.take_notices()
        notices = _Notices(pod)
        assert pod.fault is None and pod.status()["control"] == "ours"
        other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.local_port}", source_system=255,
                                           source_component=190, dialect="ardupilotmega")
        try:
            # 1. a zoom: accepted by the camera (no arbitration for zoom), noticed, re-commanded by us
            t0 = time.monotonic()
            other.mav.command_long_send(1, 100, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0,
                                        mavlink.ZOOM_TYPE_HORIZONTAL_FOV, 58.5, 0, 0, 0, 0, 0)
            ack, dt_ack = notices.wait("command", t0)
            assert ack is not None and ack["by"] == "255/190" and ack["result"] == "ACCEPTED", ack
            zoomed, dt_zoom = notices.wait("zoom", t0)  # caught on its way there
            assert zoomed is not None and "from our 48.0 deg" in zoomed["reason"], pod.status()
            assert until(lambda: pod.fault is None and pod.zoom.settled, 10.0), pod.status()
            assert abs(pod.feedback()[1].hfov_rad - cmd.hfov_rad) < 0.5 * DEG  # ours again
            # 2. pitch/yaw by command: the gimbal manager denies it (we hold primary control); noticed
            t0 = time.monotonic()
            other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0,
                                        -1.2, 30.0, math.nan, math.nan, 0, 0, 0)
            denied, dt_denied = notices.wait("command", t0)
            assert denied is not None and denied["result"] == "DENIED"
            assert denied["command"] == "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW" and pod.fault is None
            # 3. pitch/yaw by message: ignored by the manager, invisible to us, and nothing moves
            for _ in range(5):
                other.mav.gimbal_manager_set_pitchyaw_send(1, 1, 0, 0, -1.2 * DEG, 0.0, math.nan, math.nan)
            time.sleep(0.5)
            assert abs(pod.feedback()[1].pitch_rad - cmd.pitch_rad) < 0.5 * DEG and pod.fault is None
            # 4. it takes the gimbal: a fault naming it, until the operator takes it back
            t0 = time.monotonic()
            other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, -2, -2, -1, -1, 0, 0, 0)
            taken, dt_taken = notices.wait("control", t0)
            assert taken is not None and pod.fault == "gimbal control taken by 255/190"
            assert pod.status()["control"] == "taken" and pod.status()["taken_by"] == "255/190"
            assert pod.take_control()
            assert until(lambda: pod.fault is None and vehicle.primary_control == (link.sysid, link.compid), 5.0)
            assert not pod.take_control()  # ours already: nothing to send
            assert max(dt_ack, dt_zoom, dt_denied, dt_taken) < 1.0
            assert pod.status()["contests"] >= 4
        finally:
            other.close()
