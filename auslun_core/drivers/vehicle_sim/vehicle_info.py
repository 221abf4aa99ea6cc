"""What every GCS asks a vehicle first, answered by the simulated one with honest content.

:class:`VehicleInfo` is part of :class:`~auslun_core.drivers.vehicle_sim.vehicle_commands.VehicleCommands`
(the autopilot component answers):

=================================  ==========================================================
asked                              answer
=================================  ==========================================================
PARAM_REQUEST_LIST / _READ         PARAM_VALUE of each of :meth:`VehicleInfo.parameters`: the
                                   pod, camera, laser and datalink figures the world really uses
                                   (REAL32; names as the table below)
PARAM_SET                          the parameters are the world's and read-only: PARAM_VALUE
                                   with the unchanged value, MAVLink's way of saying "not set"
MISSION_REQUEST_LIST               MISSION_COUNT 0, of the type asked (mission, fence, rally):
                                   the UAV hovers; it flies no mission
MAV_CMD_REQUEST_MESSAGE 148,       AUTOPILOT_VERSION: MAVLink 2 and float parameters as
MAV_CMD_REQUEST_AUTOPILOT_...      capabilities, the package version as flight_sw_version
MAV_CMD_REQUEST_MESSAGE 242,       HOME_POSITION: the hover point in the local frame (x, y, z
MAV_CMD_GET_HOME_POSITION          NED); latitude, longitude and altitude 0, since a GNSS-denied
                                   vehicle has no geodetic fix
FILE_TRANSFER_PROTOCOL (MAVFTP)    NAK: FileNotFound to OpenFileRO (so a GCS falls back to the
                                   parameter protocol at once), UnknownCommand to the rest
(sent at 1 Hz)                     SYS_STATUS: the sensors the world has (gyro, accelerometer,
                                   barometer, vision position, laser), all healthy unless the
                                   laser is faulted; battery not measured (voltage UINT16_MAX,
                                   current and remaining -1)
=================================  ==========================================================

Parameters (degrees and seconds as the names say):

``POD_PITCH_MIN``, ``POD_PITCH_MAX`` (deg, down positive), ``POD_RATE_MAX`` (deg/s),
``POD_ZOOM_FULL_S`` (s), ``CAM_HFOV_WIDE``, ``CAM_HFOV_NARROW`` (deg), ``CAM_ZOOM_MAX`` (x),
``CAM1_HFOV``, ``CAM1_VFOV`` (deg: ArduPilot's fixed camera FOV, the lens's widest),
``LASER_RANGE_MAX`` (m), ``LASER_RATE`` (Hz), ``DL_RANGE_MAX`` (m), ``DL_RANGE_QUANT`` (m),
``DL_RATE`` (Hz), ``SYSID_THISMAV``.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Callable
from importlib import metadata
from typing import Any

import numpy as np

from auslun_core.drivers.mavlink import mavlink
from auslun_core.drivers.mavlink.frames import enu_to_ned_position
from auslun_core.lens import LensModel
from auslun_core.sim.scenario import FaultKind
from auslun_core.sim.world import World

log = logging.getLogger(__name__)

Send = Callable[..., object]

#: MAVFTP opcodes and error codes used here
FTP_OPEN_FILE_RO = 4
FTP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_ERR_FILE_NOT_FOUND = 10
_FTP_HEADER = struct.Struct("<HBBBBBxI")


def package_version_word() -> int:
    """The package version as AUTOPILOT_VERSION.flight_sw_version: major, minor, patch bytes and
    FIRMWARE_VERSION_TYPE_DEV in the low byte."""
    try:
        parts = [int(p) for p in metadata.version("auslun").split(".")[:3]]
    except (metadata.PackageNotFoundError, ValueError):
        parts = [0, 0, 0]
    parts += [0] * (3 - len(parts))
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | int(
        mavlink.FIRMWARE_VERSION_TYPE_DEV)


class VehicleInfo:
    """Parameters, mission lists, version, home and status of the simulated vehicle (module
    docstring).  ``send(component, encoder method, *args)`` as the vehicle's."""

    def __init__(self, world: World, send: Send, lens: LensModel, uav_sysid: int) -> None:
        self.world = world
        self._send = send
        self.lens = lens
        self.uav_sysid = uav_sysid
        self.param_sets_refused = 0
        self.ftp_naks = 0

    def parameters(self) -> list[tuple[str, float]]:
        """(name, value) of every parameter, in index order."""
        p = self.world.params
        aspect = self.world.scenario.mission.pod.aspect_ratio
        vfov = 2 * math.atan(math.tan(self.lens.hfov_wide_rad / 2) / aspect)
        zoom = self.world.scenario.mission.pod
        return [
            ("POD_PITCH_MIN", math.degrees(p.pod_pitch_min_rad)),
            ("POD_PITCH_MAX", math.degrees(p.pod_pitch_max_rad)),
            ("POD_RATE_MAX", math.degrees(p.pod_max_rate_rad_s)),
            ("POD_ZOOM_FULL_S", zoom.zoom_full_range_s),
            ("CAM_HFOV_WIDE", math.degrees(self.lens.hfov_wide_rad)),
            ("CAM_HFOV_NARROW", math.degrees(self.lens.hfov_narrow_rad)),
            ("CAM_ZOOM_MAX", self.lens.zoom_max),
            ("CAM1_HFOV", math.degrees(self.lens.hfov_wide_rad)),
            ("CAM1_VFOV", math.degrees(vfov)),
            ("LASER_RANGE_MAX", p.laser_max_range_m),
            ("LASER_RATE", p.laser_rate_hz),
            ("DL_RANGE_MAX", p.datalink_max_range_m),
            ("DL_RANGE_QUANT", p.noise.datalink_quantum_m),
            ("DL_RATE", p.datalink_rate_hz),
            ("SYSID_THISMAV", float(self.uav_sysid)),
        ]

    # ------------------------------------------------------------------ messages
    def handle(self, msg: Any) -> bool:
        """Answer ``msg`` if it is one of the module docstring's; True if it was."""
        mtype = msg.get_type()
        if mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if msg.target_system != self.uav_sysid:
                return True
            self._param(mtype, msg)
            return True
        if mtype == "MISSION_REQUEST_LIST":
            if msg.target_system == self.uav_sysid:
                self._send("autopilot", "mission_count_send", msg.get_srcSystem(), msg.get_srcComponent(), 0,
                           int(getattr(msg, "mission_type", 0)))
            return True
        if mtype == "FILE_TRANSFER_PROTOCOL":
            if msg.target_system == self.uav_sysid:
                self._ftp_nak(msg)
            return True
        return False

    def request(self, message_id: int) -> bool:
        """MAV_CMD_REQUEST_MESSAGE for a message answered here: sent, True; else False."""
        m = mavlink
        if message_id == m.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = m.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | m.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            self._send("autopilot", "autopilot_version_send", caps, package_version_word(), 0, 0, 0, [0] * 8,
                       [0] * 8, [0] * 8, 0, 0, 0)
            return True
        if message_id == m.MAVLINK_MSG_ID_HOME_POSITION:
            x, y, z = enu_to_ned_position(np.asarray(self.world.scenario.mission.uav_position_m, dtype=float))
            self._send("autopilot", "home_position_send", 0, 0, 0, x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                       int(round(self.world.t_s * 1e6)))
            return True
        return False

    def sys_status(self) -> None:
        """SYS_STATUS (once a second)."""
        m = mavlink
        present = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | m.MAV_SYS_STATUS_SENSOR_VISION_POSITION
                   | m.MAV_SYS_STATUS_SENSOR_LASER_POSITION)
        health = present
        if self.world.fault_active(FaultKind.LASER_NO_RETURN):
            health &= ~m.MAV_SYS_STATUS_SENSOR_LASER_POSITION
        self._send("autopilot", "sys_status_send", present, present, health, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)

    def _param(self, mtype: str, msg: Any) -> None:
        params = self.parameters()
        names = [n for n, _ in params]
        real32 = mavlink.MAV_PARAM_TYPE_REAL32
        if mtype == "PARAM_REQUEST_LIST":
            for i, (name, value) in enumerate(params):
                self._send("autopilot", "param_value_send", name.encode(), float(value), real32, len(params), i)
            return
        pid = msg.param_id.decode("utf-8", "replace") if isinstance(msg.param_id, bytes) else str(msg.param_id)
        pid = pid.rstrip("\x00")
        if mtype == "PARAM_REQUEST_READ" and msg.param_index >= 0:
            index = int(msg.param_index)
        elif pid in names:
            index = names.index(pid)
        else:
            log.info("parameter %r asked for: no such parameter", pid)
            return
        if not 0 <= index < len(params):
            return
        if mtype == "PARAM_SET":
            self.param_sets_refused += 1
            log.info("PARAM_SET %s refused: the simulated vehicle's parameters are read-only", pid)
        name, value = params[index]
        self._send("autopilot", "param_value_send", name.encode(), float(value), real32, len(params), index)

    def _ftp_nak(self, msg: Any) -> None:
        payload = bytes(msg.payload)
        if len(payload) < _FTP_HEADER.size:
            return
        seq, session, opcode, _size, _req, _burst, _offset = _FTP_HEADER.unpack_from(payload)
        error = FTP_ERR_FILE_NOT_FOUND if opcode == FTP_OPEN_FILE_RO else FTP_ERR_UNKNOWN_COMMAND
        reply = _FTP_HEADER.pack((seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0) + bytes([error])
        reply += bytes(251 - len(reply))
        self.ftp_naks += 1
        self._send("autopilot", "file_transfer_protocol_send", 0, msg.get_srcSystem(), msg.get_srcComponent(),
                   list(reply))


__all__ = ["VehicleInfo", "package_version_word"]
