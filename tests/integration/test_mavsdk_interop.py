"""Interoperability with a third-party MAVLink implementation: MAVSDK 4.x (the native Python binding).

Everything runs over real UDP sockets on 127.0.0.1; every wait is bounded and every socket and
MAVSDK instance is closed.

Part a, MAVSDK as the ground station against our :class:`SimulatedVehicle` (the vehicle sends with
``udpout`` to MAVSDK's ``udpin://127.0.0.1:PORT``):

* telemetry plugin: LOCAL_POSITION_NED, ATTITUDE, ATTITUDE_QUATERNION and ODOMETRY (NED/FRD) match
  the world's ENU/FLU truth after the conversion of :mod:`auslun_core.drivers.mavlink.frames`;
* gimbal plugin: discovery (GIMBAL_MANAGER_INFORMATION from each component, then
  GIMBAL_DEVICE_INFORMATION), primary control, pitch/yaw once (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
  yaw relative to the vehicle) and streamed (GIMBAL_MANAGER_SET_ATTITUDE with YAW_LOCK, yaw from
  north): our world's pod goes to the opposite-signed angles (pitch down / yaw left positive) and
  the plugin's attitude read-back has the MAVLink signs;
* camera plugin: discovery by CAMERA_INFORMATION and zoom by ZOOM_TYPE_RANGE (the only absolute
  zoom MAVSDK sends), mapped log-linearly to the HFOV range of the pod.

Part b, MAVSDK in server roles (one MAVSDK instance configured as the autopilot, with a camera
server component) read by our driver (``MavlinkLink("udpin:127.0.0.1:0")`` and
``mavlink_driver_set``):

* discovery by HEARTBEAT type: MAVSDK's autopilot says MAV_TYPE_GENERIC / MAV_AUTOPILOT_GENERIC
  from component 1, its camera MAV_TYPE_CAMERA from component 100;
* TelemetryServer: ``publish_position_velocity_ned`` (LOCAL_POSITION_NED) and ``publish_attitude``
  (ATTITUDE) give our ENU pose and our attitude conventions.  ``publish_odometry`` cannot be used:
  in MAVSDK 4.1.0 it is an unimplemented stub (``TelemetryServerImpl::publish_odometry`` returns
  ``Result::Unknown`` and sends nothing, and its ``Odometry.MavFrame`` enum has no
  MAV_FRAME_LOCAL_NED anyway), so the test checks that it still sends no ODOMETRY and that our pose
  came from the LOCAL_POSITION_NED + ATTITUDE path; the ODOMETRY path is covered the other way
  round (MAVSDK's Telemetry reading our vehicle) in part a;
* CameraServer: it answers MAV_CMD_REQUEST_MESSAGE(CAMERA_FOV_STATUS) with ``set_field_of_view``
  (it acks MAV_CMD_SET_MESSAGE_INTERVAL but streams nothing, so our pod polls) and our pod's HFOV
  feedback reads it.  Our pod's zoom command (MAV_CMD_SET_CAMERA_ZOOM with
  ZOOM_TYPE_HORIZONTAL_FOV) does reach it, but MAVSDK 4.1.0's CameraServer only implements
  continuous and range zoom and answers MAV_RESULT_DENIED ("Unsupported set camera zoom type
  (4)"); the test checks exactly that, and, as the nearest honest thing, that a ZOOM_TYPE_RANGE
  command on the same link reaches ``subscribe_zoom_range`` and is acknowledged.
"""

from __future__ import annotations

import dataclasses
import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe, log_unsubscribe
from mavsdk.plugins.camera import Camera
from mavsdk.plugins.camera_server import CameraFeedback, CameraServer
from mavsdk.plugins.camera_server import Information as CameraServerInformation
from mavsdk.plugins.gimbal import ControlMode, Gimbal, GimbalMode, SendMode
from mavsdk.plugins.telemetry import Telemetry
from mavsdk.plugins.telemetry_server import (
    AngularVelocityBody,
    Covariance,
    EulerAngle,
    Odometry,
    PositionBody,
    PositionNed,
    PositionVelocityNed,
    Quaternion,
    TelemetryServer,
    TelemetryServerError,
    VelocityBody,
    VelocityNed,
)
from pymavlink.quaternion import QuaternionBase  # independent of our quaternion code
from support import until as _until

from auslun_core.drivers.mavlink import MavlinkLink, mavlink, mavlink_driver_set
from auslun_core.drivers.vehicle_sim import CAMERA_COMPID, GIMBAL_COMPID, SimulatedVehicle
from auslun_core.estimation.model import NoiseParams
from auslun_core.frames import wrap_angle_rad
from auslun_core.observation import PodCommand
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams

DEG = math.pi / 180
SPEED = 10.0  # simulated seconds per wall second
QUIET = NoiseParams(range_sigma_m=1e-9, azimuth_sigma_rad=1e-9, elevation_sigma_rad=1e-9)
STILL: dict[str, Any] = {"noise": QUIET, "uav_position_jitter_m": 0.0, "uav_attitude_jitter_rad": 0.0,
                         "random_faults": (), "false_alarm_prob": 0.0}
HEADING_RAD = 50 * DEG  # ENU heading of the UAV: NED yaw 40 deg
UAV_ENU_M = (30.0, -12.0, 7.5)  # east, north, up


# --------------------------------------------------------------------------- helpers
class _MavsdkLog:
    """MAVSDK's log lines (its callback runs in MAVSDK threads), kept for assertions."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.lines: list[tuple[str, str]] = []

    def __call__(self, level: Any, message: str, file: str | None, line: int) -> bool:
        with self._lock:
            self.lines.append((level.name, message))
        return level.name == "DEBUG"  # keep MAVSDK's own stderr output for INFO and above

    def contains(self, text: str) -> bool:
        with self._lock:
            return any(text in m for _, m in self.lines)


@pytest.fixture
def mavsdk_log() -> Iterator[_MavsdkLog]:
    log = _MavsdkLog()
    log_subscribe(log)
    try:
        yield log
    finally:
        log_unsubscribe()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def _mavsdk(component_type: ComponentType, url: str) -> Iterator[tuple[Mavsdk, tuple[int, int]]]:
    """A MAVSDK instance with one connection; yields it and its own (sysid, compid)."""
    config = Configuration.create_with_component_type(component_type)
    m = Mavsdk(config)
    try:
        result = m.add_any_connection(url)
        assert result.name == "SUCCESS", f"{url}: {result!r}"
        yield m, (int(config.system_id), int(config.component_id))
    finally:
        m.destroy()
        config.destroy()


def _world() -> World:
    rng = np.random.default_rng(11)
    sc = load_scenario("yas", rng)
    sc = dataclasses.replace(sc, mission=dataclasses.replace(sc.mission, uav_position_m=UAV_ENU_M))
    return World(sc, WorldParams(uav_heading_rad=HEADING_RAD, **STILL), rng)


@contextmanager
def _gcs_against_vehicle(world: World) -> Iterator[tuple[tuple[int, int], Any, SimulatedVehicle]]:
    """MAVSDK as the GCS (udpin) and our simulated vehicle (udpout); yields (MAVSDK's ids, system, vehicle)."""
    port = _free_udp_port()
    with _mavsdk(ComponentType.GROUND_STATION, f"udpin://127.0.0.1:{port}") as (m, own_ids):
        vehicle = SimulatedVehicle(world, f"udpout:127.0.0.1:{port}", speed=SPEED)
        try:
            vehicle.start()
            system = m.first_autopilot(10.0)
            assert system is not None, "MAVSDK found no autopilot"
            yield own_ids, system, vehicle
        finally:
            vehicle.close()


def _poll(fn: Callable[[], Any], ok: Callable[[Any], bool], timeout_s: float) -> Any:
    """Call ``fn`` until ``ok(result)``; the last result (the assertion that follows says why)."""
    deadline = time.monotonic() + timeout_s
    while True:
        out = fn()
        if ok(out) or time.monotonic() >= deadline:
            return out
        time.sleep(0.05)


def _euler_deg(q: Any) -> tuple[float, float, float]:
    roll, pitch, yaw = QuaternionBase([q.w, q.x, q.y, q.z]).euler
    return math.degrees(roll), math.degrees(pitch), math.degrees(yaw)


# --------------------------------------------------------------------------- a: MAVSDK as the GCS
def test_mavsdk_telemetry_reads_the_simulated_vehicle_in_ned() -> None:
    world = _world()
    with _gcs_against_vehicle(world) as (_, system, __):
        assert system.get_system_id() == 1
        ids = _poll(system.component_ids, lambda ids: {1, CAMERA_COMPID, GIMBAL_COMPID} <= set(ids), 5.0)
        assert {1, CAMERA_COMPID, GIMBAL_COMPID} <= set(ids)
        tel = Telemetry(system)
        pvn = _poll(tel.position_velocity_ned, lambda p: math.isfinite(p.position.north_m), 5.0)
        quat = _poll(tel.attitude_quaternion, lambda q: math.isfinite(q.w), 5.0)
        euler = _poll(tel.attitude_euler, lambda e: math.isfinite(e.yaw_deg), 5.0)
        odo = _poll(tel.odometry, lambda o: o.time_usec > 0, 5.0)
        # the world's truth (ENU position, FLU attitude with pitch down and yaw left positive)
        x_e, y_n, z_u = (float(v) for v in world.uav_position_m)
        roll, pitch_down, yaw_enu = world.uav_attitude_rad
        assert (x_e, y_n, z_u) == pytest.approx(UAV_ENU_M)
        assert yaw_enu == pytest.approx(HEADING_RAD)
        # NED: north = y_N, east = x_E, down = -z_U; yaw_NED = 90 deg - yaw_ENU; pitch up = -pitch down
        ned = (pvn.position.north_m, pvn.position.east_m, pvn.position.down_m)
        assert ned == pytest.approx((y_n, x_e, -z_u), abs=1e-4)
        assert (odo.position_body.x_m, odo.position_body.y_m, odo.position_body.z_m) == pytest.approx(ned, abs=1e-4)
        yaw_ned_deg = 90.0 - math.degrees(yaw_enu)
        assert (euler.roll_deg, euler.pitch_deg, euler.yaw_deg) == pytest.approx(
            (math.degrees(roll), -math.degrees(pitch_down), yaw_ned_deg), abs=1e-3)
        for q in (quat, odo.q):
            assert _euler_deg(q) == pytest.approx((0.0, 0.0, yaw_ned_deg), abs=1e-3)
        assert yaw_ned_deg == pytest.approx(40.0)


def test_mavsdk_gimbal_commands_the_pod_with_mavlink_signs() -> None:
    world = _world()
    with _gcs_against_vehicle(world) as (own_ids, system, vehicle):
        gimbal = Gimbal(system)
        gimbals = _poll(lambda: gimbal.gimbal_list().gimbals, bool, 10.0)
        assert len(gimbals) == 1, "MAVSDK found no gimbal"
        g = gimbals[0]
        assert (g.gimbal_manager_component_id, g.gimbal_device_id) == (1, GIMBAL_COMPID)
        assert (g.vendor_name, g.model_name) == ("auslun", "simulated pod")  # GIMBAL_DEVICE_INFORMATION
        gid = g.gimbal_id
        assert gimbal.take_control(gid, ControlMode.PRIMARY).name == "SUCCESS"
        assert vehicle.primary_control == own_ids  # MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
        status = _poll(lambda: gimbal.get_control_status(gid), lambda s: s.control_mode == ControlMode.PRIMARY, 5.0)
        assert status.control_mode == ControlMode.PRIMARY  # from our GIMBAL_MANAGER_STATUS
        assert (status.sysid_primary_control, status.compid_primary_control) == own_ids

        # once, yaw relative to the vehicle: MAVLink pitch -20 (down), yaw +30 (right)
        assert gimbal.set_angles(gid, 0.0, -20.0, 30.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE).name == "SUCCESS"

        def at(pitch_down_deg: float, yaw_left_deg: float) -> Callable[[], bool]:
            def pred() -> bool:
                p, y, _ = world.pod_true
                fb = world.pod_feedback
                yaw_err = abs(float(wrap_angle_rad(y - yaw_left_deg * DEG)))
                return abs(p - pitch_down_deg * DEG) < 1e-3 and yaw_err < 1e-3 and fb.at_pitch and fb.at_yaw
            return pred

        assert _until(at(20.0, -30.0), 10.0), [math.degrees(v) for v in world.pod_true[:2]]
        fb = world.pod_feedback
        assert (fb.pitch_rad, fb.yaw_rad) == pytest.approx((20 * DEG, -30 * DEG), abs=0.05 * DEG)
        cmd = vehicle.commands.received_commands[mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW]  # not the last of all
        assert cmd.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
        assert (cmd.param1, cmd.param2) == pytest.approx((-20.0, 30.0))
        # the plugin's read-back (our GIMBAL_DEVICE_ATTITUDE_STATUS) in MAVLink signs
        att = _poll(lambda: gimbal.get_attitude(gid), lambda a: abs(a.euler_angle_forward.yaw_deg - 30.0) < 0.05, 5.0)
        assert (att.euler_angle_forward.pitch_deg, att.euler_angle_forward.yaw_deg) == pytest.approx((-20.0, 30.0),
                                                                                                     abs=0.05)
        assert att.euler_angle_north.yaw_deg == pytest.approx(30.0 + 40.0, abs=0.05)  # + the NED heading

        # streamed (GIMBAL_MANAGER_SET_ATTITUDE), yaw locked to north: 100 deg from north = 60 deg right
        def streamed() -> bool:
            gimbal.set_angles(gid, 0.0, -10.0, 100.0, GimbalMode.YAW_LOCK, SendMode.STREAM)
            return at(10.0, -60.0)()

        assert _until(streamed, 10.0), [math.degrees(v) for v in world.pod_true[:2]]
        sa = vehicle.received["GIMBAL_MANAGER_SET_ATTITUDE"]
        assert sa.flags & mavlink.GIMBAL_MANAGER_FLAGS_YAW_LOCK
        att = _poll(lambda: gimbal.get_attitude(gid), lambda a: abs(a.euler_angle_north.yaw_deg - 100.0) < 0.05, 5.0)
        assert (att.euler_angle_forward.pitch_deg, att.euler_angle_forward.yaw_deg) == pytest.approx((-10.0, 60.0),
                                                                                                     abs=0.05)
        assert att.euler_angle_north.yaw_deg == pytest.approx(100.0, abs=0.05)

        assert gimbal.release_control(gid).name == "SUCCESS"
        assert vehicle.primary_control == (0, 0)


def test_mavsdk_camera_zooms_the_pod_by_range() -> None:
    world = _world()
    zoom = world.scenario.mission.pod.zoom
    with _gcs_against_vehicle(world) as (_, system, vehicle):
        camera = Camera(system)
        cams = _poll(lambda: camera.camera_list().cameras, bool, 10.0)
        assert len(cams) == 1, "MAVSDK found no camera"
        info = cams[0]
        assert info.component_id == CAMERA_COMPID
        assert (info.vendor_name, info.model_name) == ("auslun", "simulated pod")
        for range_pct, hfov_rad in ((100.0, zoom.hfov_min_rad), (0.0, zoom.hfov_max_rad),
                                    (50.0, math.sqrt(zoom.hfov_min_rad * zoom.hfov_max_rad))):
            assert camera.zoom_range(info.component_id, range_pct).name == "SUCCESS"
            cmd = vehicle.commands.received_commands[mavlink.MAV_CMD_SET_CAMERA_ZOOM]  # MAVSDK sends others too
            assert (cmd.command, cmd.param1, cmd.param2) == (mavlink.MAV_CMD_SET_CAMERA_ZOOM, mavlink.ZOOM_TYPE_RANGE,
                                                              pytest.approx(range_pct))
            assert _until(lambda h=hfov_rad: abs(world.pod_true[2] / h - 1.0) < 1e-3 and world.pod_feedback.at_zoom,
                          10.0), (range_pct, math.degrees(world.pod_true[2]))
            assert world.pod_feedback.hfov_rad == pytest.approx(hfov_rad, rel=1e-3)
        assert zoom.hfov_min_rad < zoom.hfov_max_rad


# --------------------------------------------------------------------------- b: MAVSDK as the vehicle
def _publish_pose(ts: TelemetryServer, t0: float) -> None:
    """North -12, east 30, down -7.5 m; roll 2, pitch 5 (nose up), yaw 40 deg (from north)."""
    t_us = int((time.monotonic() - t0) * 1e6)
    ts.publish_position_velocity_ned(PositionVelocityNed(PositionNed(-12.0, 30.0, -7.5), VelocityNed(0.0, 0.0, 0.0)))
    ts.publish_attitude(EulerAngle(2.0, 5.0, 40.0, t_us), AngularVelocityBody(0.0, 0.0, 0.0))


def _until_publishing(ts: TelemetryServer, t0: float, pred: Callable[[], bool], timeout_s: float) -> bool:
    """:func:`_until`, publishing the pose on every poll (the autopilot role streams it)."""
    def publish_then(check: Callable[[], bool] = pred) -> bool:
        _publish_pose(ts, t0)
        return check()
    return _until(publish_then, timeout_s)


def test_our_driver_reads_mavsdk_telemetry_server() -> None:
    link = MavlinkLink("udpin:127.0.0.1:0")
    try:
        d = mavlink_driver_set(link)
        with _mavsdk(ComponentType.AUTOPILOT, f"udpout://127.0.0.1:{link.local_port}") as (m, _):
            ts = TelemetryServer(m.server_component())
            t0 = time.monotonic()
            ready = _until_publishing(ts, t0, lambda: bool(d.pose.has_pose)  # type: ignore[attr-defined]
                                      and link.last_message("ATTITUDE") is not None, 10.0)
            assert ready, f"no pose: components {sorted(link.components)}"
            # discovery by HEARTBEAT type: MAVSDK's autopilot role is a generic vehicle from component 1
            assert link.uav is not None and (link.uav.sysid, link.uav.compid) == (1, 1)
            assert link.uav.mav_type == mavlink.MAV_TYPE_GENERIC
            assert link.uav.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            assert d.pose.link_ok()
            _publish_pose(ts, t0)
            assert link.wait(lambda: link.last_message("LOCAL_POSITION_NED") is not None, 2.0)
            _, pos, (roll, pitch_down, yaw) = d.pose.pose()
            np.testing.assert_allclose(pos, UAV_ENU_M, atol=1e-4)  # (north -12, east 30, down -7.5) in ENU
            assert math.degrees(roll) == pytest.approx(2.0, abs=1e-4)
            assert math.degrees(pitch_down) == pytest.approx(-5.0, abs=1e-4)  # 5 deg nose up
            assert math.degrees(yaw) == pytest.approx(50.0, abs=1e-4)  # 40 deg from north = 50 deg from east
            # ODOMETRY: a stub in MAVSDK 4.1.0 (see the module docstring); our pose took the other path
            odo = Odometry(time_usec=1, frame_id=Odometry.MavFrame.ESTIM_NED, child_frame_id=Odometry.MavFrame.BODY_NED,
                           position_body=PositionBody(0.0, 0.0, 0.0), q=Quaternion(1.0, 0.0, 0.0, 0.0),
                           velocity_body=VelocityBody(0.0, 0.0, 0.0),
                           angular_velocity_body=AngularVelocityBody(0.0, 0.0, 0.0),
                           pose_covariance=Covariance([math.nan] * 21), velocity_covariance=Covariance([math.nan] * 21))
            with pytest.raises(TelemetryServerError, match="UNKNOWN"):
                ts.publish_odometry(odo)
            t1 = time.monotonic()
            assert not link.wait(lambda: link.last_message("ODOMETRY") is not None, 0.5)
            assert time.monotonic() - t1 >= 0.45
            assert link.odometry_estimator_type is None
    finally:
        link.close()


def test_our_pod_reads_mavsdk_camera_server(mavsdk_log: _MavsdkLog) -> None:
    link = MavlinkLink("udpin:127.0.0.1:0")
    try:
        d = mavlink_driver_set(link)
        with _mavsdk(ComponentType.AUTOPILOT, f"udpout://127.0.0.1:{link.local_port}") as (m, _):
            ts = TelemetryServer(m.server_component())
            cam_component = m.server_component_by_type(ComponentType.CAMERA)
            assert cam_component is not None
            cs = CameraServer(cam_component)
            assert cs.set_information(CameraServerInformation(
                vendor_name="MAVSDK", model_name="camera server", firmware_version="1", focal_length_mm=10.0,
                horizontal_sensor_size_mm=6.0, vertical_sensor_size_mm=4.0, horizontal_resolution_px=1920,
                vertical_resolution_px=1080)).name == "SUCCESS"
            assert cs.set_field_of_view(33.0, 20.0).name == "SUCCESS"
            ranges: list[float] = []

            def on_zoom_range(range_pct: float, _: Any) -> None:
                ranges.append(float(range_pct))
                cs.respond_zoom_range(CameraFeedback.OK)

            cs.subscribe_zoom_range(on_zoom_range)
            zoom_acks: list[int] = []
            link.add_handler(lambda msg: zoom_acks.append(int(msg.result)) if msg.get_type() == "COMMAND_ACK"
                             and msg.command == mavlink.MAV_CMD_SET_CAMERA_ZOOM else None)
            t0 = time.monotonic()
            found = _until_publishing(ts, t0, lambda: link.component_of_type(mavlink.MAV_TYPE_CAMERA) is not None, 10.0)
            assert found, f"components {sorted(link.components)}"
            camera = link.component_of_type(mavlink.MAV_TYPE_CAMERA)
            assert camera is not None and (camera.sysid, camera.compid) == (1, CAMERA_COMPID)
            assert camera.autopilot == mavlink.MAV_AUTOPILOT_INVALID
            # our pod's HFOV feedback is MAVSDK's set_field_of_view (CAMERA_FOV_STATUS, polled)
            assert _until_publishing(ts, t0, lambda: abs(d.pod.feedback()[1].hfov_rad - 33.0 * DEG) < 1e-6, 10.0)
            assert link.last_message("CAMERA_FOV_STATUS").vfov == pytest.approx(20.0)
            # our zoom command reaches the camera server, which refuses the HORIZONTAL_FOV type
            d.pod.command(PodCommand(0.0, 0.0, 15.0 * DEG, 20.0 * DEG))
            assert _until(lambda: bool(zoom_acks), 5.0)
            assert set(zoom_acks) == {mavlink.MAV_RESULT_DENIED}
            assert _until(lambda: mavsdk_log.contains("Unsupported set camera zoom type (4)"), 2.0)
            _, fb = d.pod.feedback()
            assert not fb.at_zoom and fb.hfov_rad == pytest.approx(33.0 * DEG, rel=1e-6)
            assert ranges == []
            # the nearest honest thing: the range zoom it implements works on the same link
            link.command_long(camera, mavlink.MAV_CMD_SET_CAMERA_ZOOM, mavlink.ZOOM_TYPE_RANGE, 40.0)
            assert _until(lambda: ranges == [40.0], 5.0), ranges
            assert _until(lambda: mavlink.MAV_RESULT_ACCEPTED in zoom_acks, 5.0), zoom_acks
    finally:
        link.close()
