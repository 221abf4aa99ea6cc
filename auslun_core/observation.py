"""What crosses the boundary between the drivers and the core, one tick at a time.

Drivers stamp every observation with its time; the core never reads a clock.  Radians,
metres, seconds, local ENU frame; pod angles pitch-down / yaw-left positive, relative to the
UAV body.  Image quantities are normalised: ``u`` right, ``v`` down in [-1, 1]; a box width is
a fraction of the image width.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from auslun_core.types import FloatArray


class Identity(StrEnum):
    """Who a detection is, by template: the target, our USV, or another vessel."""

    TARGET = "target"
    USV = "usv"
    OTHER = "other"


@dataclass(frozen=True)
class Detection:
    """One detector output on one frame.

    Attributes:
        identity: template match.
        confidence: score in [0, 1].
        u, v: box centre (the tracking point), normalised.
        width: box width as a fraction of the image width.
    """

    identity: Identity
    confidence: float
    u: float
    v: float
    width: float


@dataclass(frozen=True)
class PodFeedback:
    """Measured pod state.

    Attributes:
        pitch_rad, yaw_rad: gimbal angles relative to the body.
        hfov_rad: current horizontal FOV.
        at_pitch, at_yaw, at_zoom: the chi flags: each axis has reached its command.
    """

    pitch_rad: float
    yaw_rad: float
    hfov_rad: float
    at_pitch: bool = True
    at_yaw: bool = True
    at_zoom: bool = True

    @property
    def settled(self) -> bool:
        return self.at_pitch and self.at_yaw and self.at_zoom


@dataclass(frozen=True)
class Observation:
    """Everything the supervisor sees at one tick.

    Attributes:
        t_s: time of the tick.
        uav_position_m: VIO position of the UAV in L.
        uav_attitude_rad: (roll, pitch, yaw) of the body, R_L_B = Rz Ry Rx.
        pod: pod feedback.
        detections: this frame's detections (empty: none).
        laser_range_m: a laser return that arrived at this tick (None: none).
        datalink_range_m: a datalink range to the USV that arrived at this tick.
        usv_lidar_acquired: the USV reports close-range LiDAR acquisition of the target.
        link_ok: the UAV link is alive (heartbeats); False means the rest is stale.
        pod_fault: why the pod cannot be trusted to follow our commands (e.g. another
            controller took the gimbal); None: it can.
        clock_s: the driver clock when the observation was put together (>= t_s): a frame that
            reaches the GCS late (video over a network) has ``clock_s - t_s`` of latency.
            None: the same as ``t_s`` (the simulator, onboard detections).
    """

    t_s: float
    uav_position_m: FloatArray
    uav_attitude_rad: tuple[float, float, float]
    pod: PodFeedback
    detections: tuple[Detection, ...] = ()
    laser_range_m: float | None = None
    datalink_range_m: float | None = None
    usv_lidar_acquired: bool = False
    link_ok: bool = True
    clock_s: float | None = None
    pod_fault: str | None = None


@dataclass(frozen=True)
class PodCommand:
    """Pod set-point (the paper's u_p = [theta_p, theta_y, phi_h]) with its rate.

    Attributes:
        pitch_rad, yaw_rad: gimbal angles relative to the body.
        hfov_rad: HFOV set-point.
        max_rate_rad_s: largest angular rate to get there (a sweep is a slow move).
        laser_on: laser rangefinder enabled.
    """

    pitch_rad: float
    yaw_rad: float
    hfov_rad: float
    max_rate_rad_s: float
    laser_on: bool = False


@dataclass(frozen=True)
class UsvCommand:
    """Navigation command for the USV: target-relative vector and heading (local frame).

    Attributes:
        t_s: time of the estimates used.
        vector_m: n_{v->t}.
        heading_rad: psi_n.
        heading_sigma_rad: its uncertainty.
        distance_m: horizontal distance to the target.
    """

    t_s: float
    vector_m: FloatArray
    heading_rad: float
    heading_sigma_rad: float
    distance_m: float


@dataclass(frozen=True)
class Event:
    """Something the operator and the record should know, with its time and reason."""

    t_s: float
    kind: str
    reason: str
    data: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Actions:
    """What the supervisor returns from one tick."""

    pod: PodCommand
    usv: UsvCommand | None = None
    events: tuple[Event, ...] = ()
