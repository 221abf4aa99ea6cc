"""MAVLink drivers against the simulated MAVLink vehicle over real UDP sockets on 127.0.0.1.

The GCS side (:class:`MavlinkLink`) listens with ``udpin`` on a free port chosen by the OS; the
vehicle sends to it with ``udpout``.  Every wait is bounded; every socket is closed.  The
second half runs the driver contract suite of ``tests/contracts/drivers.py`` (the same checks
as on the simulated drivers) against a MAVLink harness.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from contracts.drivers import CHECKS, Harness, contract_world_params
from support import until as _until
from support_mavlink import QUIET, SPEED, STILL, connected, sim_world

from auslun_core.drivers.mavlink import (
    DIALECT,
    USV_NAV_TYPE_MASK,
    LinkParams,
    MavlinkLink,
    MavlinkPose,
    mavlink,
    mavutil,
    message_name,
)
from auslun_core.drivers.mavlink.frames import (
    enu_to_ned_attitude,
    gimbal_status_to_pod,
    mavlink_to_pod_angles,
    ned_to_enu_attitude,
    pod_to_gimbal_status,
    pod_to_mavlink_angles,
    quat_to_euler,
)
from auslun_core.drivers.vehicle_sim import SimulatedVehicle
from auslun_core.frames import R_L_B, wrap_angle_rad
from auslun_core.lens import pinhole_lens
from auslun_core.observation import PodCommand, UsvCommand
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams

DEG = math.pi / 180
_world, _connected = sim_world, connected


# --------------------------------------------------------------------------- pure conversions
def test_sign_pair_is_an_involution_and_negates() -> None:
    assert pod_to_mavlink_angles(0.1, 0.2) == (-0.1, -0.2)
    assert mavlink_to_pod_angles(*pod_to_mavlink_angles(0.3, -0.4)) == (0.3, -0.4)


def test_attitude_conversion_matches_the_rotation_matrices() -> None:
    T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <-> NED
    F = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD
    rng = np.random.default_rng(3)
    for _ in range(50):
        roll, pitch, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi)
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                                  math.sin(yaw))
        R_ned_frd = (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
                     @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))
        enu = ned_to_enu_attitude(roll, pitch, yaw)
        np.testing.assert_allclose(R_L_B(*enu), T @ R_ned_frd @ F, atol=1e-12)
        np.testing.assert_allclose(enu_to_ned_attitude(*enu), (roll, pitch, yaw), atol=1e-12)


def test_gimbal_quaternion_round_trip_with_body_attitude() -> None:
    rng = np.random.default_rng(4)
    for _ in range(100):
        att = (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-math.pi, math.pi))
        pitch, yaw = rng.uniform(-0.5, 1.4), rng.uniform(-3.0, 3.0)
        q = pod_to_gimbal_status(pitch, yaw, att)
        p2, y2 = gimbal_status_to_pod(q, False, att)
        assert p2 == pytest.approx(pitch, abs=1e-9)
        assert float(wrap_angle_rad(y2 - yaw)) == pytest.approx(0.0, abs=1e-9)
    # level body: the quaternion's Euler angles are the MAVLink-signed pod angles
    _, pitch_up, yaw_right = quat_to_euler(pod_to_gimbal_status(10 * DEG, 20 * DEG, (0.0, 0.0, 0.3)))
    assert (pitch_up, yaw_right) == pytest.approx((-10 * DEG, -20 * DEG), abs=1e-12)


# --------------------------------------------------------------------------- over UDP
def test_components_are_discovered_by_heartbeat_type_and_control_is_taken() -> None:
    with _connected(_world()) as (link, vehicle, _):
        assert link.uav is not None and link.uav.mav_type == mavlink.MAV_TYPE_QUADROTOR
        assert link.usv is not None and link.usv.mav_type == mavlink.MAV_TYPE_SURFACE_BOAT
        assert link.usv.sysid != link.uav.sysid
        gimbal = link.component_of_type(mavlink.MAV_TYPE_GIMBAL)
        camera = link.component_of_type(mavlink.MAV_TYPE_CAMERA)
        assert gimbal is not None and camera is not None and gimbal.compid != camera.compid
        assert link.ack(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE) == mavlink.MAV_RESULT_ACCEPTED
        assert vehicle.primary_control == (link.sysid, link.compid) == (250, mavlink.MAV_COMP_ID_MISSIONPLANNER)
        assert link.last_message("GIMBAL_MANAGER_INFORMATION") is not None
        assert link.odometry_estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VIO


def test_acks_for_another_gcs_are_not_taken_and_the_address_is_configurable() -> None:
    """Behind a router the link sees COMMAND_ACKs meant for other GCSs: only those addressed to
    us (or to anyone, MAVLink 1 style) are kept.  Our address is LinkParams.sysid/compid."""
    from pymavlink import mavutil

    link = MavlinkLink("udpin:127.0.0.1:0", LinkParams(sysid=42, compid=191))
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{link.local_port}", source_system=1, source_component=1,
                                      dialect="ardupilotmega")
    try:
        cmd = mavlink.MAV_CMD_SET_CAMERA_ZOOM
        peer.mav.command_ack_send(cmd, mavlink.MAV_RESULT_DENIED, 0, 0, 255, 190)  # QGC's
        peer.mav.command_ack_send(cmd, mavlink.MAV_RESULT_DENIED, 0, 0, 42, 1)  # our system, another component
        assert _until(lambda: link.foreign_acks == 2, 5.0)
        assert link.ack(cmd) is None
        peer.mav.command_ack_send(cmd, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 42, 191)
        assert _until(lambda: link.ack(cmd) == mavlink.MAV_RESULT_ACCEPTED, 5.0)
        peer.mav.command_ack_send(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 0, 0)  # anyone
        assert _until(lambda: link.ack(mavlink.MAV_CMD_REQUEST_MESSAGE) == mavlink.MAV_RESULT_ACCEPTED, 5.0)
        got = peer.recv_match(type="HEARTBEAT", blocking=True, timeout=5.0)  # our heartbeat says who we are
        assert got is not None and (got.get_srcSystem(), got.get_srcComponent()) == (42, 191)
        assert got.type == mavlink.MAV_TYPE_GCS
    finally:
        peer.close()
        link.close()
    for bad in ({"sysid": 0}, {"compid": 256}, {"sysid": True}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            LinkParams(**bad)  # type: ignore[arg-type]


def test_another_gcs_taking_the_gimbal_is_a_pod_fault_and_the_supervisor_holds() -> None:
    """A second GCS (QGroundControl's 255/190) takes primary control of the gimbal manager: the
    pod reports a fault naming it, the observation carries it, the supervisor holds with a
    ``pod_fault`` event; when control is ours again the fault clears."""
    from pymavlink import mavutil

    from auslun_core.sim.runner import supervisor_for

    world = _world(params=WorldParams(**STILL))
    with _connected(world) as (link, vehicle, d):
        pod: Any = d.pod
        assert pod.fault is None and vehicle.primary_control == (link.sysid, link.compid)
        sup = supervisor_for(world.scenario)
        from auslun_core.supervision.modes import OperatorCommand
        sup.step(d.observe(), (OperatorCommand("start"),))
        other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.local_port}", source_system=255,
                                           source_component=190, dialect="ardupilotmega")
        try:
            other.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, -2, -2, -1, -1, 0, 0, 0)
            assert _until(lambda: pod.fault is not None, 5.0)
            assert pod.fault == "gimbal control taken by 255/190"
            obs = d.observe()
            assert obs.pod_fault == pod.fault
            acts = sup.step(obs)
            ev = [e for e in acts.events if e.kind == "pod_fault"]
            assert ev and "255/190" in ev[0].reason and acts.usv is None
            assert link.foreign_acks >= 1  # the vehicle's ACCEPTED went to the other GCS, not taken as ours
            # the operator takes it back
            link.command_long(link.uav, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1, 0, 0, 0)
            assert _until(lambda: pod.fault is None, 5.0)
            back = sup.step(d.observe())
            assert any(e.kind == "pod_fault" and "ours again" in e.reason for e in back.events)
        finally:
            other.close()


def test_pod_command_converges_with_mavlink_signs() -> None:
    world = _world(params=WorldParams(**STILL))
    with _connected(world) as (link, vehicle, d):
        d.pod.command(PodCommand(10 * DEG, 20 * DEG, 20 * DEG, 20 * DEG))
        assert _until(lambda: d.pod.feedback()[1].settled and abs(d.pod.feedback()[1].yaw_rad - 20 * DEG) < 0.1 * DEG,
                      5.0)
        _, fb = d.pod.feedback()
        assert fb.pitch_rad == pytest.approx(10 * DEG, abs=0.01 * DEG)
        assert fb.yaw_rad == pytest.approx(20 * DEG, abs=0.01 * DEG)
        # raw MAVLink: the command the vehicle received and the attitude it reported
        sp = vehicle.received["GIMBAL_MANAGER_SET_PITCHYAW"]
        assert math.degrees(sp.pitch) == pytest.approx(-10.0, abs=1e-4)
        assert math.degrees(sp.yaw) == pytest.approx(-20.0, abs=1e-4)
        assert sp.flags & mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME
        st = link.last_message("GIMBAL_DEVICE_ATTITUDE_STATUS")
        from pymavlink.quaternion import QuaternionBase  # independent of our quaternion code
        roll, pitch, yaw = QuaternionBase(list(st.q)).euler
        assert math.degrees(pitch) == pytest.approx(-10.0, abs=0.01)
        assert math.degrees(yaw) == pytest.approx(-20.0, abs=0.01)
        assert st.flags & mavlink.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
        # the world's pod really went 10 deg down and 20 deg left
        pitch_true, yaw_true, _ = world.pod_true
        assert (pitch_true, yaw_true) == pytest.approx((10 * DEG, 20 * DEG), abs=1e-4)


def test_zoom_command_and_camera_fov_status() -> None:
    with _connected(_world(params=WorldParams(**STILL))) as (link, vehicle, d):
        d.pod.command(PodCommand(5 * DEG, 0.0, 10 * DEG, 20 * DEG))
        assert _until(lambda: d.pod.feedback()[1].at_zoom, 5.0)
        zoom = vehicle.received["COMMAND_LONG"]
        assert zoom.command == mavlink.MAV_CMD_SET_CAMERA_ZOOM
        assert (zoom.param1, zoom.param2) == (mavlink.ZOOM_TYPE_HORIZONTAL_FOV, pytest.approx(10.0))
        assert link.ack(mavlink.MAV_CMD_SET_CAMERA_ZOOM) == mavlink.MAV_RESULT_ACCEPTED
        fov = link.last_message("CAMERA_FOV_STATUS")
        assert fov.hfov == pytest.approx(10.0, rel=0.005)
        assert d.pod.feedback()[1].hfov_rad == pytest.approx(10 * DEG, rel=0.005)


def test_zoom_by_range_against_the_ardupilot_style_vehicle() -> None:
    """ArduPilot with a SIYI pod: HFOV DENIED, so the pod zooms by RANGE through the lens model,
    closed on CAMERA_SETTINGS.zoomLevel; the frames' HFOV is the lens's at the reported level,
    never the fixed CAMERA_FOV_STATUS hfov."""
    world = _world(params=WorldParams(**STILL))
    zoom = world.scenario.mission.pod.zoom
    lens = pinhole_lens("mission pod", zoom.hfov_max_rad, zoom.hfov_min_rad)
    with _connected(world, lens=lens, autopilot="ardupilot") as (link, vehicle, d):
        pod = d.pod
        for target_deg in (10.0, 4.0):
            pod.command(PodCommand(5 * DEG, 0.0, target_deg * DEG, 20 * DEG))  # type: ignore[union-attr]
            assert _until(lambda: pod.zoom.settled, 15.0), pod.zoom.method  # type: ignore[attr-defined]
            assert pod.zoom.method == "range" and mavlink.ZOOM_TYPE_HORIZONTAL_FOV in pod.zoom.refused  # type: ignore[attr-defined]
            assert vehicle.received["COMMAND_LONG"].param1 == mavlink.ZOOM_TYPE_RANGE
            true_hfov = world.pod_feedback.hfov_rad
            assert abs(true_hfov - target_deg * DEG) <= 0.5 * DEG  # the pod is where it was asked to be
            assert abs(d.pod.feedback()[1].hfov_rad - true_hfov) <= 0.05 * DEG  # and the frames say so
            assert pod.zoom.rounds_to_settle is not None and pod.zoom.rounds_to_settle <= 3  # type: ignore[attr-defined]
        # the camera's FOV status is ArduPilot's fixed CAMx_HFOV, not the zoom
        assert link.last_message("CAMERA_FOV_STATUS").hfov == pytest.approx(math.degrees(zoom.hfov_max_rad), rel=1e-3)


@pytest.mark.parametrize(("name", "targets_deg"), [("siyi_zr10", (30.0, 8.0, 3.0)), ("siyi_a8_mini", (60.0, 25.0))])
def test_zoom_by_range_settles_on_a_shipped_siyi_lens(name: str, targets_deg: tuple[float, ...]) -> None:
    """``sim-vehicle --lens NAME --autopilot ardupilot`` against the same record on the GCS: each
    commanded HFOV within 0.5 deg of the truth in at most 3 feedback rounds, or, where the
    camera's multiplier in tenths cannot get that close (a wide HFOV: 0.1x is over 1 deg there),
    at the nearest HFOV it can take."""
    from auslun_core.camera import ZoomModel
    from auslun_core.lens import load_lenses

    lens = load_lenses()[name]
    sc = load_scenario("yas", np.random.default_rng(7))
    pod = dataclasses.replace(sc.mission.pod, zoom=ZoomModel(lens.hfov_narrow_rad, lens.hfov_wide_rad), lens=lens)
    world = World(dataclasses.replace(sc, mission=dataclasses.replace(sc.mission, pod=pod)), WorldParams(**STILL),
                  np.random.default_rng(7))
    with _connected(world, lens=lens, autopilot="ardupilot") as (_link, vehicle, d):
        pod_driver: Any = d.pod
        for target_deg in targets_deg:
            pod_driver.command(PodCommand(5 * DEG, 0.0, target_deg * DEG, 20 * DEG))
            assert _until(lambda: pod_driver.zoom.settled, 15.0), pod_driver.zoom.method
            assert pod_driver.zoom.method == "range"
            tenths = range(10, int(10 * lens.zoom_max) + 1)
            best = min(abs(lens.hfov_for_zoom(k / 10) - target_deg * DEG) for k in tenths)
            err = abs(world.pod_feedback.hfov_rad - target_deg * DEG)
            assert err <= max(0.5 * DEG, best + 0.01 * DEG), (target_deg, math.degrees(err), math.degrees(best))
            assert pod_driver.zoom.rounds_to_settle is not None and pod_driver.zoom.rounds_to_settle <= 3
        assert vehicle.commands.lens.name == name


def test_an_ardupilot_gimbal_gets_angles_alone_at_our_rate() -> None:
    """ArduPilot ignores GIMBAL_MANAGER_SET_PITCHYAW with angles and rates together: against it
    the pod sends angles alone (NaN rates) and limits a large slew's rate itself with a moving
    setpoint."""
    world = _world(params=WorldParams(**STILL))
    with _connected(world, autopilot="ardupilot") as (link, vehicle, d):
        assert link.uav is not None and link.uav.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        d.pod.command(PodCommand(5 * DEG, 0.0, 20 * DEG, 20 * DEG))
        assert _until(lambda: abs(world.pod_true[1]) < 0.5 * DEG, 10.0)
        t0 = world.t_s
        d.pod.command(PodCommand(5 * DEG, 30 * DEG, 20 * DEG, 10 * DEG))  # 30 deg at 10 deg/s: 3 s
        assert _until(lambda: abs(world.pod_true[1] - 30 * DEG) < 0.5 * DEG, 20.0)
        assert world.t_s - t0 >= 2.5  # our rate, not the pod's top rate
        # the step that reaches the command is sent at once, not at the next re-send (1 wall s = 10 s here)
        assert _until(lambda: abs(world.pod_true[1] - 30 * DEG) < 0.01 * DEG, 20.0)
        assert world.t_s - t0 < 4.5
        msg = vehicle.received["GIMBAL_MANAGER_SET_PITCHYAW"]
        assert math.isnan(msg.pitch_rate) and math.isnan(msg.yaw_rate)
        assert vehicle.commands.ignored_pitchyaw == 0


@pytest.mark.parametrize(("autopilot", "rate_hz"), [("auslun", 10.0), ("ardupilot", 20.0)])
def test_attitude_streams_at_the_autopilots_rate(autopilot: str, rate_hz: float) -> None:
    """ArduPilot streams ATTITUDE at 20 Hz, our own vehicle at its 10 Hz step; the gimbal's
    attitude comes at the 10 Hz our pod asks for (SET_MESSAGE_INTERVAL, honoured) on both.
    Counted over 2 s of vehicle time."""
    world = _world(params=WorldParams(**STILL))
    stamps: dict[str, list[int]] = {"ATTITUDE": [], "GIMBAL_DEVICE_ATTITUDE_STATUS": []}
    with _connected(world, autopilot=autopilot) as (link, _vehicle, _d):
        link.add_handler(lambda msg: stamps[msg.get_type()].append(int(msg.time_boot_ms))
                         if msg.get_type() in stamps else None)
        t0 = link.clock_s
        assert link.wait(lambda: link.clock_s >= t0 + 2.2, 10.0)
    for name, ts in stamps.items():
        window = [t for t in ts if t0 * 1e3 + 100 <= t <= t0 * 1e3 + 2100]
        expected_hz = rate_hz if name == "ATTITUDE" else 10.0
        assert len(window) == pytest.approx(2.0 * expected_hz, abs=2), (name, len(window))
        assert all(b > a for a, b in zip(window, window[1:], strict=False)), name  # strictly later stamps


@pytest.mark.parametrize("autopilot", ["auslun", "ardupilot"])
def test_earth_frame_yaw_needs_yaw_lock_on_ardupilot(autopilot: str) -> None:
    """AP_Mount reads the yaw as earth-frame only with GIMBAL_MANAGER_FLAGS_YAW_LOCK; our own
    vehicle also takes YAW_IN_EARTH_FRAME.  DO_GIMBAL_MANAGER_PITCHYAW takes degrees."""
    world = _world(params=WorldParams(**STILL))
    m = mavlink
    with _connected(world, autopilot=autopilot) as (link, vehicle, d):
        heading_ned = enu_to_ned_attitude(*world.uav_attitude_rad)[2]
        target = link.uav
        assert target is not None

        def pitchyaw(yaw_right_rad: float, flags: int) -> float:
            link.send(lambda mv: mv.gimbal_manager_set_pitchyaw_send(
                target.sysid, target.compid, flags, 0, -5 * DEG, yaw_right_rad, math.nan, math.nan))
            time.sleep(0.3)
            assert _until(lambda: world.pod_feedback.settled, 10.0)
            return world.pod_true[1]  # our yaw: left of the nose

        earth = heading_ned - 20 * DEG  # 20 deg left of the nose, as an angle from north
        assert pitchyaw(earth, m.GIMBAL_MANAGER_FLAGS_YAW_LOCK) == pytest.approx(20 * DEG, abs=0.2 * DEG)
        body_read = float(wrap_angle_rad(-earth))  # the same number read as right of the nose
        got = pitchyaw(earth, m.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME)
        assert got == pytest.approx(body_read if autopilot == "ardupilot" else 20 * DEG, abs=0.2 * DEG)
        link.command_long(target, m.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -5.0, 15.0, math.nan, math.nan,
                          m.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, 0, 0)  # degrees; 15 right
        assert _until(lambda: abs(world.pod_true[1] + 15 * DEG) < 0.2 * DEG, 10.0), world.pod_true
        assert link.wait(lambda: link.ack(m.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW) == m.MAV_RESULT_ACCEPTED, 2.0)


@pytest.mark.parametrize(("distance_m", "messages", "source"), [
    (400.0, ("DISTANCE_SENSOR",), "DISTANCE_SENSOR"),
    (1500.0, ("DISTANCE_SENSOR", "RANGEFINDER"), "RANGEFINDER"),  # beyond the uint16 cm range
])
def test_laser_returns_only_when_aligned(distance_m: float, messages: tuple[str, ...], source: str) -> None:
    bearing = 30 * DEG
    target = (distance_m * math.cos(bearing), distance_m * math.sin(bearing))
    world = _world(params=WorldParams(laser_hits_hull=True, **STILL), target_xy_m=target,
                   traffic=())
    h = world.scenario.mission.uav_position_m[2]
    on_target = PodCommand(math.atan2(h, distance_m), bearing, 10 * DEG, 20 * DEG, laser_on=True)
    with _connected(world, laser_messages=messages) as (link, _, d):
        d.pod.command(dataclasses.replace(on_target, laser_on=False))  # aligned, laser off
        t0 = link.clock_s
        assert link.wait(lambda: link.clock_s > t0 + 3.0, 3.0)
        assert d.laser.latest() is None
        d.pod.command(dataclasses.replace(on_target, pitch_rad=-10 * DEG))  # laser on, pointing at the sky
        assert _until(lambda: d.pod.feedback()[1].settled, 3.0)
        d.laser.latest()
        t0 = link.clock_s
        assert link.wait(lambda: link.clock_s > t0 + 3.0, 3.0)
        assert d.laser.latest() is None
        d.pod.command(on_target)  # on the target, laser on
        got: list[tuple[float, float]] = []

        def collect() -> bool:
            r = d.laser.latest()
            if r is not None:
                got.append(r)
            return len(got) >= 2

        assert _until(collect, 5.0)
        slant = math.hypot(distance_m, h)
        assert all(abs(r - slant) < 1.0 for _, r in got)
        assert got[0][0] < got[1][0]
        assert d.laser.source == source  # type: ignore[attr-defined]
        ds = link.last_message("DISTANCE_SENSOR")
        if source == "DISTANCE_SENSOR":  # a custom orientation says which: the pod's, in the body frame
            from pymavlink.quaternion import QuaternionBase

            assert ds.orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM and ds.covariance == 255
            assert sum(v * v for v in ds.quaternion) == pytest.approx(1.0, abs=1e-5)
            _, pitch_up, yaw_right = QuaternionBase(list(ds.quaternion)).euler
            assert (-pitch_up, -yaw_right) == pytest.approx((on_target.pitch_rad, on_target.yaw_rad), abs=0.01)


def test_datalink_range_is_quantized_and_returned_once() -> None:
    world = _world()
    with _connected(world) as (_, __, d):
        got: list[tuple[float, float]] = []

        def collect() -> bool:
            r = d.datalink.range_to_usv()
            if r is not None:
                got.append(r)
                assert d.datalink.range_to_usv() is None
            return len(got) >= 3

        assert _until(collect, 5.0)
        true_range = float(np.linalg.norm(world.usv_position_m - world.uav_position_m))
        for _, r in got:
            assert r == pytest.approx(round(r / 10.0) * 10.0, abs=1e-3)
            assert abs(r - true_range) <= 10.0
        assert got[0][0] < got[1][0] < got[2][0]
        assert d.datalink.usv_link_ok()  # type: ignore[attr-defined]
        assert d.datalink.lidar_acquired() is False


def test_pose_is_converted_from_ned_to_enu() -> None:
    heading = 50 * DEG
    rng = np.random.default_rng(1)
    sc = load_scenario("yas", rng)
    sc = dataclasses.replace(sc, mission=dataclasses.replace(sc.mission, uav_position_m=(30.0, -12.0, 7.5)))
    world = World(sc, WorldParams(uav_heading_rad=heading, **STILL), rng)
    with _connected(world) as (link, _, d):
        t, pos, att = d.pose.pose()
        np.testing.assert_allclose(pos, (30.0, -12.0, 7.5), atol=1e-4)
        assert att == pytest.approx((0.0, 0.0, heading), abs=1e-6)
        assert t > 0
        odo = link.last_message("ODOMETRY")
        assert (odo.x, odo.y, odo.z) == pytest.approx((-12.0, 30.0, -7.5), abs=1e-4)  # north, east, down
        lpn = link.last_message("LOCAL_POSITION_NED")
        assert (lpn.x, lpn.y, lpn.z) == pytest.approx((-12.0, 30.0, -7.5), abs=1e-4)
        assert link.last_message("ATTITUDE").yaw == pytest.approx(math.pi / 2 - heading, abs=1e-6)
        # the pod feedback is body-relative whatever the heading
        d.pod.command(PodCommand(4 * DEG, -15 * DEG, 30 * DEG, 20 * DEG))
        assert _until(lambda: d.pod.feedback()[1].settled and abs(d.pod.feedback()[1].yaw_rad + 15 * DEG) < 0.1 * DEG,
                      5.0)
        assert d.pod.feedback()[1].pitch_rad == pytest.approx(4 * DEG, abs=0.01 * DEG)


def test_navigation_command_reaches_the_usv_with_the_enu_heading() -> None:
    world = _world()
    with _connected(world) as (_, vehicle, d):
        heading = 30 * DEG
        cmd = UsvCommand(0.0, np.array([100.0, 50.0, 0.0]), heading, 0.02, math.hypot(100, 50))
        d.datalink.send_navigation(cmd)
        t0 = time.monotonic()
        assert _until(lambda: len(vehicle.navigation) >= 3, 2.0)  # one call, then repeated at >= 2 Hz
        assert time.monotonic() - t0 < 1.5
        nav = vehicle.navigation[-1]
        assert nav.coordinate_frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED
        assert nav.type_mask == USV_NAV_TYPE_MASK == 2556
        assert (nav.x_ned, nav.y_ned) == pytest.approx((50.0, 100.0))
        assert nav.yaw_ned == pytest.approx(60 * DEG, abs=1e-6)
        assert nav.command.heading_rad == pytest.approx(heading, abs=1e-6)
        np.testing.assert_allclose(nav.command.vector_m, (100.0, 50.0, 0.0), atol=1e-4)
        # keep commanding: the simulated USV turns to the commanded ENU heading
        def turned() -> bool:
            d.datalink.send_navigation(cmd)
            return abs(float(wrap_angle_rad(world.usv_heading_rad - heading))) < 2 * DEG

        assert _until(turned, 5.0), math.degrees(world.usv_heading_rad)


def test_heartbeat_timeout_is_link_loss() -> None:
    with _connected(_world(), LinkParams(heartbeat_timeout_s=1.2)) as (_, vehicle, d):
        assert d.pose.link_ok()
        vehicle.link_down = True
        t0 = time.monotonic()
        assert _until(lambda: not d.pose.link_ok(), 3.0)
        assert time.monotonic() - t0 >= 0.15  # not at once: on a heartbeat timeout
        # the USV's own heartbeat times out on its own clock: wait for it too (not in the same instant)
        assert _until(lambda: not d.datalink.usv_link_ok(), 3.0)  # type: ignore[attr-defined]
        assert d.observe().link_ok is False
        vehicle.link_down = False
        assert _until(d.pose.link_ok, 2.5)


# --------------------------------------------------------------------------- contract suite
def _mavlink_harness() -> Any:
    world = _world(42, contract_world_params())
    cm = _connected(world)
    link, _, d = cm.__enter__()
    dt = 0.1

    def step() -> None:
        t0 = link.clock_s
        assert link.wait(lambda: link.clock_s >= t0 + dt - 1e-6, 1.0), "vehicle stopped ticking"

    return Harness(d, step, lambda: cm.__exit__(None, None, None), settle_ticks=200, world=world)


@pytest.fixture(params=[_mavlink_harness], ids=["mavlink"])
def harness(request: pytest.FixtureRequest) -> Iterator[Any]:
    h = request.param()
    try:
        yield h
    finally:
        h.close()


@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__.removeprefix("check_"))
def test_mavlink_drivers_keep_the_contract(check: Callable[[Harness], None], harness: Harness) -> None:
    check(harness)


def test_the_pods_own_chi_flags_are_used_when_reported() -> None:
    # with the 0.71 deg feedback noise the driver's own tolerance test cannot tell 0.5 deg from
    # "there": the vehicle's reported flags (NAMED_VALUE_INT pod_chi) must decide
    world = _world(params=WorldParams())
    with _connected(world) as (link, vehicle, d):
        d.pod.command(PodCommand(5 * DEG, 0.0, 10 * DEG, 20 * DEG))
        assert _until(lambda: d.pod.feedback()[1].settled, 5.0)
        d.pod.command(PodCommand(5 * DEG, 2.0 * DEG, 10 * DEG, 0.1 * DEG))  # 20 s of vehicle time to get there
        time.sleep(0.2)
        assert not d.pod.feedback()[1].at_yaw  # the world's pod is still moving
        assert _until(lambda: d.pod.feedback()[1].at_yaw, 20.0)
        assert world.pod_feedback.at_yaw
        assert link.last_message("NAMED_VALUE_INT") is not None


@pytest.mark.parametrize("autopilot", ["auslun", "ardupilot"])
def test_a_full_mission_over_mavlink_reaches_handoff(autopilot: str) -> None:
    from auslun_core.drivers.vehicle_sim.loopback import run_mavlink_mission

    sc = load_scenario("corridor", np.random.default_rng([3, 1]))
    res = run_mavlink_mission(sc, 3, speed=SPEED, wall_timeout_s=120.0, autopilot=autopilot)
    modes = [m["mode"] for m in res.modes]
    assert res.outcome == "handoff", modes
    for mode in ("SEARCH", "TRACK_TARGET", "CONFIRM", "ACQUIRE_USV", "GUIDE", "HANDOFF", "DONE"):
        assert mode in modes
    assert res.target_error_m is not None and res.target_error_m < 10.0
    assert res.estimator["target"]["bearing_range"] >= 10  # laser-gated updates over the link


def test_sim_vehicle_command_serves_a_gcs_link() -> None:
    import subprocess

    link = MavlinkLink("udpin:127.0.0.1:0")
    try:
        proc = subprocess.Popen([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--scenario", "corridor",
                                 "--udp", f"127.0.0.1:{link.local_port}", "--duration", "8"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            assert link.wait(lambda: link.uav is not None and link.usv is not None, 15.0)
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    finally:
        link.close()
    bad = subprocess.run([sys.executable, "-m", "auslun_core.cli", "sim-vehicle", "--udp", "nowhere"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "--udp" in bad.stderr


# --------------------------------------------------------------------------- onboard detections
def test_detection_payload_round_trip_truncation_and_refusals() -> None:
    from auslun_core.drivers.mavlink import MAX_DETECTIONS_PER_MESSAGE, decode_detections, encode_detections
    from auslun_core.observation import Detection, Identity

    dets = [Detection(Identity.TARGET, 0.9, 0.25, -0.5, 0.1), Detection(Identity.USV, 0.6, -0.75, 0.125, 0.05),
            Detection(Identity.OTHER, 0.7, 0.0, 0.0, 0.2)]
    data = encode_detections(dets)
    assert len(data) == 58 and data[0] == 3
    back = decode_detections(np.asarray(data, dtype=np.float32))  # floats on the wire
    assert [b.identity for b in back] == [Identity.TARGET, Identity.OTHER, Identity.USV]  # most confident first
    for b in back:
        orig = next(d for d in dets if d.identity == b.identity)
        assert (b.confidence, b.u, b.v, b.width) == pytest.approx((orig.confidence, orig.u, orig.v, orig.width),
                                                                   abs=1e-6)
    many = [Detection(Identity.OTHER, i / 20, 0.0, 0.0, 0.1) for i in range(12)]
    kept = decode_detections(encode_detections(many))
    assert len(kept) == MAX_DETECTIONS_PER_MESSAGE and min(k.confidence for k in kept) == pytest.approx(0.15)
    assert decode_detections(encode_detections([])) == ()
    with pytest.raises(ValueError, match=r"data\[0\]"):
        decode_detections([10.0] + [0.0] * 57)
    with pytest.raises(ValueError, match=r"data\[1\]"):
        decode_detections([1.0, 7.0, 0.5, 0.0, 0.0, 0.1, 0.0] + [0.0] * 51)
    with pytest.raises(ValueError, match="out of range"):
        decode_detections([1.0, 0.0, 1.5, 0.0, 0.0, 0.1, 0.0] + [0.0] * 51)


def test_onboard_detections_arrive_with_the_frame_time_and_bad_ones_are_dropped() -> None:
    from auslun_core.drivers.mavlink import DETECTIONS_NAME, MavlinkDetector

    world = _world(params=WorldParams(false_alarm_prob=1.0))  # a false alarm on every frame
    with _connected(world) as (link, vehicle, d):
        det = d.detector
        assert isinstance(det, MavlinkDetector)
        assert _until(lambda: det.frames >= 20, 5.0)
        t, dets = det.detections()
        assert abs(t - link.clock_s) <= 0.3  # the frame's own time, on the vehicle clock
        assert _until(lambda: len(det.detections()[1]) > 0, 5.0)
        before = det.rejected
        vehicle._send("camera", "debug_float_array_send", 0, DETECTIONS_NAME.encode(), 0, [99.0] + [0.0] * 57)
        assert _until(lambda: det.rejected == before + 1, 2.0)
        # the same name from the USV's system is not the camera's: ignored, not counted
        vehicle._send("usv", "debug_float_array_send", 0, DETECTIONS_NAME.encode(), 0, [99.0] + [0.0] * 57)
        time.sleep(0.3)
        assert det.rejected == before + 1
    silent = _world()
    with _connected(silent, onboard_detections=False) as (link, vehicle, d):
        time.sleep(0.5)
        assert d.detector.frames == 0 and d.detector.detections()[1] == ()  # type: ignore[attr-defined]


def test_feedback_at_gives_the_pod_angles_of_an_earlier_frame_time() -> None:
    from auslun_core.drivers.mavlink import MavlinkPod
    from auslun_core.drivers.mavlink.frames import interpolate_samples as _interpolate

    assert _interpolate([(0.0, 1.0), (1.0, 3.0)], 0.25) == pytest.approx(1.5)
    assert _interpolate([(0.0, 1.0), (1.0, 3.0)], -5.0) == 1.0 and _interpolate([(0.0, 1.0), (1.0, 3.0)], 9.0) == 3.0
    # across +-pi the shorter way round
    assert abs(_interpolate([(0.0, math.pi - 0.1), (1.0, -math.pi + 0.1)], 0.5, wrap=True)) == pytest.approx(math.pi)
    world = _world(params=WorldParams(noise=QUIET))
    with _connected(world) as (link, vehicle, d):
        pod = d.pod
        assert isinstance(pod, MavlinkPod)
        pod.command(PodCommand(5 * DEG, 0.0, 10 * DEG, 20 * DEG))
        assert _until(lambda: pod.feedback()[1].settled, 5.0)
        pod.command(PodCommand(5 * DEG, 60 * DEG, 10 * DEG, 20 * DEG))  # a 3 s slew of vehicle time
        seen: list[tuple[float, float]] = []
        t_end = time.monotonic() + 3.0 / SPEED
        while time.monotonic() < t_end:
            msg = link.last_message("GIMBAL_DEVICE_ATTITUDE_STATUS")
            if msg is not None:
                seen.append((msg.time_boot_ms / 1e3, pod.feedback()[1].yaw_rad))
            time.sleep(0.01)
        assert _until(lambda: pod.feedback()[1].settled, 5.0)
        now_yaw = pod.feedback()[1].yaw_rad
        moving = [(t, y) for t, y in seen if 5 * DEG < y < 55 * DEG]
        assert len(moving) >= 3
        for t, y in moving:
            assert pod.feedback_at(t)[1].yaw_rad == pytest.approx(y, abs=0.6 * DEG)  # one status period of slew
            assert abs(pod.feedback_at(t)[1].yaw_rad - now_yaw) > 4 * DEG  # not the latest angle
        # observe() pairs the frame with the pod at the frame time
        t_frame = d.detector.detections()[0]
        assert d.observe().pod.yaw_rad == pytest.approx(pod.feedback_at(t_frame)[1].yaw_rad)


def test_the_vehicle_honours_message_intervals_rate_control_and_neutral() -> None:
    """What a second GCS or MAVProxy sends is honoured or refused, never accepted and ignored:
    SET_MESSAGE_INTERVAL sets a streamed message's rate (-1 stops it, 0 restores it, other
    messages UNSUPPORTED); rates without angles turn the pod at those rates (0 stops it); the
    NEUTRAL flag points it level along the nose."""
    world = _world(params=WorldParams(**STILL))
    m = mavlink
    with _connected(world) as (link, vehicle, d):
        uav = link.uav
        assert uav is not None
        seen: list[float] = []
        link.add_handler(lambda msg: seen.append(msg.time_boot_ms / 1e3) if msg.get_type() == "ATTITUDE" else None)

        def count_over(seconds: float) -> int:
            seen.clear()
            t0 = link.clock_s
            assert link.wait(lambda: link.clock_s >= t0 + seconds, 10.0)
            return sum(t0 < t <= t0 + seconds for t in seen)

        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, 200_000)  # 5 Hz
        assert link.wait(lambda: link.ack(m.MAV_CMD_SET_MESSAGE_INTERVAL) == m.MAV_RESULT_ACCEPTED, 2.0)
        assert 8 <= count_over(2.0) <= 12
        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, -1)  # off
        time.sleep(0.3)
        assert count_over(1.0) == 0
        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_ATTITUDE, 0)  # default again
        assert count_over(1.0) >= 8
        link.command_long(uav, m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_RAW_IMU, 100_000)
        assert link.wait(lambda: link.ack(m.MAV_CMD_SET_MESSAGE_INTERVAL) == m.MAV_RESULT_UNSUPPORTED, 2.0)

        def pitchyaw(pitch: float, yaw: float, pitch_rate: float, yaw_rate: float, flags: int) -> None:
            link.send(lambda mv: mv.gimbal_manager_set_pitchyaw_send(uav.sysid, uav.compid, flags, 0, pitch, yaw,
                                                                     pitch_rate, yaw_rate))

        vehicle_frame = m.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME
        pitchyaw(-5 * DEG, 0.0, math.nan, math.nan, vehicle_frame)
        assert _until(lambda: world.pod_feedback.settled and abs(world.pod_true[1]) < 0.1 * DEG, 10.0)
        t0, yaw0 = world.t_s, world.pod_true[1]
        pitchyaw(math.nan, math.nan, math.nan, 10 * DEG, vehicle_frame)  # 10 deg/s to the right
        assert _until(lambda: world.t_s >= t0 + 2.0, 10.0)
        turned = float(wrap_angle_rad(yaw0 - world.pod_true[1]))  # ours is yaw left
        assert turned / (world.t_s - t0) == pytest.approx(10 * DEG, rel=0.15)
        pitchyaw(math.nan, math.nan, 0.0, 0.0, vehicle_frame)  # stop
        time.sleep(0.3)
        held = world.pod_true[1]
        t1 = world.t_s
        assert _until(lambda: world.t_s >= t1 + 1.0, 10.0)
        assert world.pod_true[1] == pytest.approx(held, abs=0.05 * DEG)
        pitchyaw(math.nan, math.nan, math.nan, math.nan, m.GIMBAL_MANAGER_FLAGS_NEUTRAL)  # "mount center"
        assert _until(lambda: abs(world.pod_true[0]) < 0.1 * DEG and abs(world.pod_true[1]) < 0.1 * DEG, 10.0)


def test_the_vehicle_answers_what_every_gcs_asks_first() -> None:
    """Parameters (listed, read, refused to set), empty mission/fence/rally lists, AUTOPILOT_VERSION,
    HOME_POSITION, SYS_STATUS and a MAVFTP NAK: what QGroundControl needs to call a vehicle ready."""
    world = _world(params=WorldParams(**STILL))
    m = mavlink
    got: dict[str, list[Any]] = {}
    with _connected(world, autopilot="ardupilot") as (link, vehicle, _d):
        uav = link.uav
        assert uav is not None
        link.add_handler(lambda msg: got.setdefault(msg.get_type(), []).append(msg))
        link.send(lambda mv: mv.param_request_list_send(uav.sysid, uav.compid))
        assert link.wait(lambda: len({p.param_id for p in got.get("PARAM_VALUE", [])}) >= 15, 5.0)
        params = {p.param_id: p for p in got["PARAM_VALUE"]}
        count = params["POD_RATE_MAX"].param_count
        assert len(params) == count and sorted(p.param_index for p in params.values()) == list(range(count))
        assert params["POD_RATE_MAX"].param_value == pytest.approx(math.degrees(world.params.pod_max_rate_rad_s))
        assert params["CAM1_HFOV"].param_value == pytest.approx(math.degrees(vehicle.commands.lens.hfov_wide_rad),
                                                                rel=1e-5)
        assert params["LASER_RANGE_MAX"].param_value == pytest.approx(world.params.laser_max_range_m)
        got["PARAM_VALUE"] = []
        link.send(lambda mv: mv.param_set_send(uav.sysid, uav.compid, b"POD_RATE_MAX", 99.0,
                                               m.MAV_PARAM_TYPE_REAL32))
        assert link.wait(lambda: bool(got.get("PARAM_VALUE")), 3.0)
        assert got["PARAM_VALUE"][-1].param_value == pytest.approx(20.0)  # unchanged: refused
        assert vehicle.commands.info.param_sets_refused == 1
        link.send(lambda mv: mv.param_request_read_send(uav.sysid, uav.compid, b"", 0))
        assert link.wait(lambda: got["PARAM_VALUE"][-1].param_index == 0, 3.0)
        for mission_type in (m.MAV_MISSION_TYPE_MISSION, m.MAV_MISSION_TYPE_FENCE, m.MAV_MISSION_TYPE_RALLY):
            link.send(lambda mv, t=mission_type: mv.mission_request_list_send(uav.sysid, uav.compid, t))
            assert link.wait(lambda t=mission_type: any(c.mission_type == t and c.count == 0
                                                         for c in got.get("MISSION_COUNT", [])), 3.0)
        link.command_long(uav, m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert link.wait(lambda: "AUTOPILOT_VERSION" in got, 3.0)
        assert got["AUTOPILOT_VERSION"][0].capabilities & m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        link.command_long(uav, m.MAV_CMD_GET_HOME_POSITION)
        assert link.wait(lambda: "HOME_POSITION" in got, 3.0)
        home = got["HOME_POSITION"][0]
        assert -home.z == pytest.approx(world.scenario.mission.uav_position_m[2], abs=0.01)  # NED: up is -z
        assert link.wait(lambda: link.ack(m.MAV_CMD_GET_HOME_POSITION) == m.MAV_RESULT_ACCEPTED, 3.0)
        assert link.wait(lambda: "SYS_STATUS" in got, 3.0)
        st = got["SYS_STATUS"][0]
        assert st.onboard_control_sensors_present & m.MAV_SYS_STATUS_SENSOR_VISION_POSITION
        assert st.voltage_battery == 0xFFFF and st.battery_remaining == -1  # not measured, and said so
        assert link.wait(lambda: any(h.get_srcComponent() == uav.compid for h in got.get("HEARTBEAT", [])), 3.0)
        hb = next(h for h in got["HEARTBEAT"] if h.get_srcComponent() == uav.compid)
        assert hb.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 5  # hovering in LOITER
        fov = link.last_message("CAMERA_FOV_STATUS")
        assert fov.lat_camera == fov.lon_image == 0x7FFFFFFF  # unknown, not (0, 0)
        det = link.last_message("DEBUG_FLOAT_ARRAY")
        assert det.array_id == 0 and det.data[57] > 0  # the instance; the frame counter in the last float
        ftp = [0] * 251
        ftp[3] = 4  # OpenFileRO
        link.send(lambda mv: mv.file_transfer_protocol_send(0, uav.sysid, uav.compid, ftp))
        assert link.wait(lambda: "FILE_TRANSFER_PROTOCOL" in got, 3.0)
        nak = bytes(got["FILE_TRANSFER_PROTOCOL"][0].payload)
        assert (nak[3], nak[5], nak[12]) == (129, 4, 10)  # NAK of OpenFileRO: FileNotFound


# --------------------------------------------------------------------------- message rates
def _vehicle_time_s(msg: Any) -> float | None:
    """The vehicle time a message carries (s): ``time_usec``, else ``time_boot_ms``; None: none."""
    if hasattr(msg, "time_usec"):
        return float(msg.time_usec) / 1e6
    return float(msg.time_boot_ms) / 1e3 if hasattr(msg, "time_boot_ms") else None


def _key(msg: Any) -> str:
    """The message's type, with its name for NAMED_VALUE_* and DEBUG_FLOAT_ARRAY."""
    mtype = msg.get_type()
    return f"{mtype} {message_name(msg)}" if mtype.startswith(("NAMED_VALUE", "DEBUG_FLOAT")) else mtype


def _counts(stamps: dict[str, list[float]], t0_s: float, t1_s: float) -> dict[str, int]:
    """Messages per key with a vehicle time in [t0_s, t1_s)."""
    return {k: sum(t0_s <= t < t1_s for t in ts) for k, ts in list(stamps.items())}


@contextmanager
def _listened(world: World, **vehicle_kw: Any) -> Iterator[tuple[Callable[[float], None], SimulatedVehicle,
                                                             dict[str, list[float]], Any]]:
    """A vehicle at x SPEED toward a bare pymavlink socket that asks for nothing: ``run(t_s)``
    reads until the vehicle time reaches ``t_s`` (bounded), stamps collects the vehicle times of
    each key, the connection sends."""
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect=DIALECT, source_system=250, source_component=190)
    stamps: dict[str, list[float]] = {}
    vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{conn.port.getsockname()[1]}", speed=SPEED, **vehicle_kw)

    def run(t_s: float) -> None:
        deadline = time.monotonic() + 2.0 + (t_s - world.t_s) / SPEED * 3
        while world.t_s < t_s:
            assert time.monotonic() < deadline, f"vehicle time {world.t_s:.1f} s, {t_s:.1f} s awaited"
            msg = conn.recv_match(blocking=True, timeout=0.05)
            while msg is not None:
                t = _vehicle_time_s(msg)
                if t is not None and msg.get_srcSystem() == 1:
                    stamps.setdefault(_key(msg), []).append(t)
                msg = conn.recv_match(blocking=False)

    try:
        vehicle.start()
        yield run, vehicle, stamps, conn
    finally:
        vehicle.close()
        conn.close()


@pytest.mark.parametrize("autopilot", ["auslun", "ardupilot"])
def test_the_vehicle_streams_at_its_default_rates_and_the_camera_also_on_change(autopilot: str) -> None:
    """Nobody asks for a rate: every streamed message comes at the rate of the table (per second of
    vehicle time; x10 sends ten times as many per wall second), the per-frame ones as the world
    produces them, in all 74 a second where one per step was 100 (120 for ArduPilot); CAMERA_FOV_STATUS
    and CAMERA_SETTINGS come at every step while the pod turns and zooms and at 2 Hz again after."""
    from auslun_core.drivers.vehicle_sim.vehicle_commands import ARDUPILOT_RATES_HZ, DEFAULT_RATES_HZ

    rates = ARDUPILOT_RATES_HZ if autopilot == "ardupilot" else DEFAULT_RATES_HZ
    world = _world(params=WorldParams(**STILL))
    with _listened(world, autopilot=autopilot) as (run, vehicle, stamps, conn):
        run(1.0)
        t0, wall0 = world.t_s + 0.025, time.monotonic()  # window edges between the (half) steps
        run(t0 + 4.1)
        wall_s = time.monotonic() - wall0
        got = _counts(stamps, t0, t0 + 4.0)
        for name, hz in rates.items():
            # the ArduPilot style's between-step sends are skipped when the vehicle runs a step late
            slack = 4 if hz > 1 / 0.1 else 1
            assert 4.0 * hz - slack <= got.get(name, 0) <= 4.0 * hz + 1, (name, got)
        assert got["DEBUG_FLOAT_ARRAY auslun_det"] == pytest.approx(40, abs=1)  # one per camera frame
        assert got.get("NAMED_VALUE_INT pod_chi", 0) == (0 if autopilot == "ardupilot" else got[
            "GIMBAL_DEVICE_ATTITUDE_STATUS"])  # with each gimbal attitude
        total_hz = sum(got.values()) / 4.0
        assert total_hz <= 76, got  # 74 in both styles; one of each per step was 100 and 120 a second
        assert (world.t_s - t0) / wall_s == pytest.approx(SPEED, rel=0.3)  # the wall rate is x SPEED
        # turn the pod 40 deg (20 deg/s, 2 s) and zoom: the camera reports every step meanwhile
        conn.mav.gimbal_manager_set_pitchyaw_send(1, 1, mavlink.GIMBAL_MANAGER_FLAGS_YAW_IN_VEHICLE_FRAME, 0,
                                                  -5 * DEG, 40 * DEG, math.nan, math.nan)
        conn.mav.command_long_send(1, 100, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0, mavlink.ZOOM_TYPE_RANGE, 50.0,
                                   0, 0, 0, 0, 0)
        assert _until(lambda: abs(world.pod_true[1]) > 1 * DEG, 2.0)
        t1 = world.t_s + 0.025
        run(t1 + 1.2)
        moving = _counts(stamps, t1, t1 + 1.0)
        assert abs(world.pod_true[1]) < 39 * DEG  # still turning through the window
        assert moving["CAMERA_FOV_STATUS"] == pytest.approx(10, abs=1)
        assert moving["CAMERA_SETTINGS"] == pytest.approx(10, abs=1)
        assert _until(lambda: world.pod_feedback.settled and abs(world.pod_true[1] + 40 * DEG) < 0.01 * DEG, 5.0)
        run(world.t_s + 0.6)
        t2 = world.t_s + 0.025
        run(t2 + 3.1)
        still = _counts(stamps, t2, t2 + 3.0)
        assert still["CAMERA_FOV_STATUS"] == pytest.approx(6, abs=1)
        assert still["CAMERA_SETTINGS"] == pytest.approx(6, abs=1)
        assert vehicle.sent_counts["CAMERA_FOV_STATUS"] >= len(stamps["CAMERA_FOV_STATUS"])


def _link_stamps(link: MavlinkLink) -> dict[str, list[float]]:
    """The vehicle times of the UAV's messages by key, from now on (a handler of ``link``)."""
    stamps: dict[str, list[float]] = {}

    def on(msg: Any) -> None:
        t = _vehicle_time_s(msg)
        if t is not None and link.from_uav(msg):
            stamps.setdefault(_key(msg), []).append(t)

    link.add_handler(on)
    return stamps


def _measure(link: MavlinkLink, stamps: dict[str, list[float]], seconds: float) -> dict[str, float]:
    """Rates (Hz of vehicle time) over the next ``seconds`` of vehicle time, window edges between steps."""
    t0 = link.clock_s + 0.125
    assert link.wait(lambda: link.clock_s >= t0 + seconds + 0.1, 3.0 + seconds / SPEED * 3)
    return {k: n / seconds for k, n in _counts(stamps, t0, t0 + seconds).items()}


def test_the_gcs_asks_a_slow_vehicle_for_the_rates_it_needs() -> None:
    """Against a vehicle that streams slowly by default, the pose's and the pod's
    SET_MESSAGE_INTERVAL requests set the rates they need (pose 10 Hz; pod 5 and 10 Hz, cameras
    10 Hz), measured over 4 s of vehicle time (0.4 s wall at x10); the wall rate is ten times."""
    world = _world(params=WorldParams(**STILL))
    slow = {"ODOMETRY": 1.0, "GIMBAL_DEVICE_ATTITUDE_STATUS": 2.0, "GIMBAL_MANAGER_STATUS": 1.0,
            "CAMERA_FOV_STATUS": 1.0, "CAMERA_SETTINGS": 1.0}
    with _connected(world, rates_hz=slow) as (link, vehicle, d):
        stamps = _link_stamps(link)
        pose = d.pose
        assert isinstance(pose, MavlinkPose)
        assert link.wait(lambda: pose.interval_results == {"ODOMETRY": mavlink.MAV_RESULT_ACCEPTED}
                         and len(vehicle.commands.intervals) == 5, 5.0)
        assert vehicle.commands.intervals["ODOMETRY"] == pytest.approx(0.1)
        wall0 = time.monotonic()
        rates = _measure(link, stamps, 4.0)
        wall_s = time.monotonic() - wall0
        asked = {"ODOMETRY": 10.0, "GIMBAL_DEVICE_ATTITUDE_STATUS": 10.0, "GIMBAL_MANAGER_STATUS": 5.0,
                 "CAMERA_FOV_STATUS": 10.0, "CAMERA_SETTINGS": 10.0}
        for name, hz in asked.items():
            assert rates[name] == pytest.approx(hz, abs=0.25), (name, rates)  # one message in 4 s
        assert rates["ODOMETRY"] * 4.0 * (1.0 / wall_s) == pytest.approx(10.0 * SPEED, rel=0.35)  # per wall s
        assert rates["LOCAL_POSITION_NED"] == pytest.approx(5.0, abs=0.25)  # not asked: the default
        assert link.odometry_estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VIO  # the pose from ODOMETRY


@pytest.mark.parametrize("fallback_refused", [False, True], ids=["fallback", "all_refused"])
def test_a_vehicle_refusing_the_odometry_rate_gets_the_other_pose_path_asked_for(
        fallback_refused: bool, caplog: pytest.LogCaptureFixture) -> None:
    """A vehicle without ODOMETRY that refuses its interval (UNSUPPORTED): the pose asks for
    LOCAL_POSITION_NED and ATTITUDE at 10 Hz instead and gets them; when those are refused too
    (DENIED) it goes on with what streams (their defaults), each refusal logged once, asking no more."""
    caplog.set_level(logging.WARNING, logger="auslun_core.drivers.mavlink.sensors")
    m = mavlink
    refused = {"ODOMETRY": int(m.MAV_RESULT_UNSUPPORTED)}
    if fallback_refused:
        refused |= {"LOCAL_POSITION_NED": int(m.MAV_RESULT_DENIED), "ATTITUDE": int(m.MAV_RESULT_DENIED)}
    world = _world(params=WorldParams(**STILL))
    link_params = LinkParams(setup_retry_s=0.2)
    with _connected(world, link_params, rates_hz={"ODOMETRY": 0.0, "LOCAL_POSITION_NED": 2.0, "ATTITUDE": 2.0},
                    refused_intervals=refused) as (link, vehicle, d):
        stamps = _link_stamps(link)
        pose = d.pose
        assert isinstance(pose, MavlinkPose)
        assert link.wait(lambda: len(pose.interval_results) == 3, 5.0), pose.interval_results
        fallback_result = m.MAV_RESULT_DENIED if fallback_refused else m.MAV_RESULT_ACCEPTED
        expected = {"ODOMETRY": m.MAV_RESULT_UNSUPPORTED} | dict.fromkeys(("LOCAL_POSITION_NED", "ATTITUDE"),
                                                                          fallback_result)
        assert pose.interval_results == expected
        requests: list[int] = []
        handle = vehicle.commands.handle

        def counting(msg: Any) -> None:
            if msg.get_type() == "COMMAND_LONG" and msg.command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
                requests.append(int(msg.param1))
            handle(msg)

        vehicle.commands.handle = counting  # type: ignore[method-assign]
        rates = _measure(link, stamps, 4.0)
        hz = 2.0 if fallback_refused else 10.0
        assert rates["LOCAL_POSITION_NED"] == pytest.approx(hz, abs=0.25), rates
        assert rates["ATTITUDE"] == pytest.approx(hz, abs=0.25), rates
        assert "ODOMETRY" not in rates
        t_pose = pose.pose()[0]
        assert link.wait(lambda: pose.pose()[0] > t_pose, 2.0)  # the pose goes on
        assert link.odometry_estimator_type is None
        time.sleep(3 * link_params.setup_retry_s)  # bounded: three retry periods more
        assert requests == []  # answered: not asked again
    warned = [r.getMessage() for r in caplog.records]
    assert len(warned) == (3 if fallback_refused else 1), warned
    assert "ODOMETRY" in warned[0] and "UNSUPPORTED" in warned[0]
