"""The simulated world of a mission: the pod of a fixed-hover UAV, the vessels (the
non-cooperative target, our USV, traffic), the detector, the laser rangefinder, the datalink
and the fault modes, advanced tick by tick.

Conventions are those of :mod:`auslun_core.sim.measurement_chain`: the UAV hovers with a small
jitter and the VIO pose it reports is its true pose; the pod is stabilised, so its line of
sight follows the commanded angles whatever the body attitude (the gimbal angles relative to
the body compensate the jitter); the paper's bearing noise sigma_alpha, sigma_epsilon lives in
the pod-angle feedback, while the image point is accurate to a few pixels.

* Pod: pitch and yaw move toward the command at ``min(command rate, pod_max_rate_rad_s)``
  per axis (yaw the short way round), zoom at a constant rate in ln(HFOV); the chi flags hold
  when an axis is within its tolerance of the command.
* Detector (one frame per :meth:`World.advance`): a vessel whose centre projects into the
  image is detected with probability ``min(logistic((w - w_50) / s), p_max)`` in its apparent
  width fraction ``w = L / (2 depth tan(H/2))``; identity confusion, box jitter, false alarms
  (the sensor models are in :mod:`auslun_core.sim.sensing`).
* Vessels: traffic moves at constant velocity; the target too, or, with a turn rate
  ``omega`` (:attr:`Scenario.target_turn_rate_rad_s`), along the circular arc of a velocity
  vector turning at ``omega``, in closed form (:func:`target_arc_xy_m`); the USV follows its
  commanded heading.
* Laser (1 Hz): on, pod settled, a vessel within the beam and within range: the range of the
  nearest such vessel + N(0, sigma_rho).  Datalink (1 Hz): UAV-to-USV range + N(0, sigma_rho),
  quantized, within range; it carries the navigation command and the USV's LiDAR flag.

Every random draw uses the ``numpy.random.Generator`` passed in: the same seed and the same
commands give the same observation stream.
"""

from __future__ import annotations

import logging
import math
from typing import NamedTuple

import numpy as np

from auslun_core.frames import wrap_angle_rad
from auslun_core.observation import Detection, Identity, PodCommand, PodFeedback, UsvCommand
from auslun_core.sim.faults import FaultRate, FaultTimeline, draw_random_faults
from auslun_core.sim.scenario import FaultKind, FaultSpec, Scenario
from auslun_core.sim.sensing import detect_frame, laser_true_range_m, stabilised_gimbal
from auslun_core.sim.world_params import WorldParams
from auslun_core.types import FloatArray

__all__ = ["Arrival", "FaultRate", "World", "WorldParams", "target_arc_xy_m"]


log = logging.getLogger(__name__)

#: Index of the target and of the USV in the world's vessel arrays (traffic follows).
TARGET_INDEX = 0
USV_INDEX = 1

_EPS_T = 1e-6  # tolerance on periodic schedules (accumulated float time)


def target_arc_xy_m(xy0_m: FloatArray, v0_m_s: FloatArray, turn_rate_rad_s: float, t_s: float) -> FloatArray:
    """Position at ``t_s`` of a point starting at ``xy0_m`` with velocity ``v0_m_s`` turning at a
    constant ``turn_rate_rad_s`` (counter-clockwise positive): ``p0 + integral of R(w s) v0 ds``
    over [0, t], i.e. ``p0 + (sin(wt) v0 + (1 - cos(wt)) J v0) / w`` with J the quarter turn
    (a straight line for w = 0)."""
    w = turn_rate_rad_s
    if w == 0.0:
        return xy0_m + v0_m_s * t_s
    a = math.sin(w * t_s) / w
    b = 2.0 * math.sin(0.5 * w * t_s) ** 2 / w  # (1 - cos(wt)) / w without the cancellation
    vx, vy = float(v0_m_s[0]), float(v0_m_s[1])
    return xy0_m + np.array([a * vx - b * vy, b * vx + a * vy])


class Arrival(NamedTuple):
    """A range that arrived at ``t_s``; ``seq`` counts arrivals (a driver returns each once)."""

    seq: int
    t_s: float
    range_m: float


class World:
    """The simulated world of one run (see the module docstring for the models).

    Args:
        scenario: mission, target, USV dock region, traffic, fault schedule and duration.
        params: world parameters (None: defaults).
        rng: the generator of every random draw (USV start, random faults, per-tick noise).

    ``advance(dt_s)`` moves everything by ``dt_s`` and produces one camera frame; the drivers
    of :mod:`auslun_core.sim.drivers` read the outputs below.  Commands
    (:meth:`command_pod`, :meth:`send_navigation`) take effect from the next advance.
    """

    def __init__(self, scenario: Scenario, params: WorldParams | None, rng: np.random.Generator) -> None:
        p = params if params is not None else WorldParams()
        self.scenario = scenario
        self.params = p
        self._rng = rng
        m = scenario.mission
        self._t = 0.0
        # pod -------------------------------------------------------------
        zoom = m.pod.zoom
        self._hfov_min, self._hfov_max = zoom.hfov_min_rad, zoom.hfov_max_rad
        self._aspect = m.pod.aspect_ratio
        self._zoom_rate = max(math.log(self._hfov_max / self._hfov_min), 1e-6) / p.zoom_full_range_s
        self._pitch = p.pod_initial_pitch_rad
        self._yaw = float(wrap_angle_rad(p.pod_initial_yaw_rad))
        self._log_hfov = math.log(self._hfov_max)
        self._cmd: PodCommand | None = None
        self._cmd_pitch, self._cmd_yaw, self._cmd_log_hfov = self._pitch, self._yaw, self._log_hfov
        self._cmd_rate = p.pod_max_rate_rad_s
        self._chi = (True, True, True)
        # vessels ---------------------------------------------------------
        traffic = scenario.traffic
        n = 2 + len(traffic)
        self._n = n
        self._p0 = np.zeros((n, 2))
        self._vel = np.zeros((n, 2))
        self._p0[TARGET_INDEX] = scenario.target_xy_m
        self._vel[TARGET_INDEX] = scenario.target_velocity_m_s
        self._target_turn = scenario.target_turn_rate_rad_s
        self._target_at: tuple[float, FloatArray] = (math.nan, np.zeros(2))  # (t, xy): _target_xy
        for k, v in enumerate(traffic, start=2):
            self._p0[k] = (v.x_m, v.y_m)
            self._vel[k] = (v.vx_m_s, v.vy_m_s)
        self._lengths = np.array([p.target_length_m, p.usv_length_m] + [v.length_m for v in traffic])
        self._identities = (Identity.TARGET, Identity.USV) + (Identity.OTHER,) * len(traffic)
        self._pos = np.zeros((n, 3))
        dock = scenario.dock
        r = dock.radius_m * math.sqrt(rng.random())
        b = rng.uniform(-math.pi, math.pi)
        self._usv_x = dock.x_m + r * math.cos(b)
        self._usv_y = dock.y_m + r * math.sin(b)
        self._usv_psi = rng.uniform(-math.pi, math.pi)
        self._usv_speed = 0.0
        self._usv_cmd_heading: float | None = None
        self._usv_cmd_t = -math.inf
        self._lidar_true = False
        self._lidar_reported = False
        # faults ----------------------------------------------------------
        self._timelines = {k: FaultTimeline() for k in FaultKind}
        self._faults: list[FaultSpec] = []
        for f in (*scenario.faults, *draw_random_faults(p.random_faults, scenario.duration_s, rng)):
            self._add_fault(f)
        self._active: dict[FaultKind, int] = dict.fromkeys(FaultKind, -1)
        self._outlier_offsets: dict[int, tuple[float, float]] = {}
        # outputs ---------------------------------------------------------
        self._uav_base = np.asarray(m.uav_position_m, dtype=float)
        self._uav_pos = self._uav_base.copy()
        self._uav_att = (0.0, 0.0, p.uav_heading_rad)
        self._feedback = PodFeedback(self._pitch, self._yaw, self._hfov_max)
        self._detections: tuple[Detection, ...] = ()
        self._laser: Arrival | None = None
        self._datalink: Arrival | None = None
        self._laser_period = 1.0 / p.laser_rate_hz
        self._datalink_period = 1.0 / p.datalink_rate_hz
        self._next_laser_t = self._laser_period
        self._next_datalink_t = self._datalink_period
        self._n_normal = 10 + 4 * n
        self._n_uniform = 6 + 4 * n
        self._update_faults()
        self._sense()

    # ----------------------------------------------------------------------- stepping
    @property
    def t_s(self) -> float:
        """Simulated time (s)."""
        return self._t

    def advance(self, dt_s: float) -> None:
        """Move the pod, the vessels and the UAV by ``dt_s`` and take one camera frame."""
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s: must be a finite number > 0, got {dt_s!r}")
        self._t += dt_s
        self._update_faults()
        self._step_pod(dt_s)
        self._step_usv(dt_s)
        self._sense()

    def command_pod(self, cmd: PodCommand) -> None:
        """Set the pod's set-point (angles relative to the body), rate limit and laser switch."""
        for name in ("pitch_rad", "yaw_rad", "hfov_rad", "max_rate_rad_s"):
            v = getattr(cmd, name)
            if not math.isfinite(v):
                raise ValueError(f"PodCommand.{name}: must be finite, got {v!r}")
        if cmd.hfov_rad <= 0:
            raise ValueError(f"PodCommand.hfov_rad: must be > 0, got {cmd.hfov_rad!r}")
        if cmd.max_rate_rad_s < 0:
            raise ValueError(f"PodCommand.max_rate_rad_s: must be >= 0, got {cmd.max_rate_rad_s!r}")
        p = self.params
        self._cmd = cmd
        self._cmd_pitch = min(max(cmd.pitch_rad, p.pod_pitch_min_rad), p.pod_pitch_max_rad)
        self._cmd_yaw = float(wrap_angle_rad(cmd.yaw_rad))
        self._cmd_log_hfov = math.log(min(max(cmd.hfov_rad, self._hfov_min), self._hfov_max))
        self._cmd_rate = min(cmd.max_rate_rad_s, p.pod_max_rate_rad_s)

    def send_navigation(self, cmd: UsvCommand) -> None:
        """Datalink uplink: the USV steers to ``cmd.heading_rad`` (lost in a gap or out of range)."""
        if not math.isfinite(cmd.heading_rad):
            raise ValueError(f"UsvCommand.heading_rad: must be finite, got {cmd.heading_rad!r}")
        if not self._link_up():
            log.debug("t=%.1f s: navigation command not delivered (datalink down)", self._t)
            return
        self._usv_cmd_heading = cmd.heading_rad
        self._usv_cmd_t = self._t

    def force_visual_loss(self, t_start_s: float, duration_s: float) -> None:
        """Add a visual-loss interval (USV detections suppressed), e.g. from an operator trigger."""
        self._add_fault(FaultSpec(FaultKind.VISUAL_LOSS, t_start_s, duration_s))
        self._update_faults()

    # ----------------------------------------------------------------------- outputs
    @property
    def pod_feedback(self) -> PodFeedback:
        """Measured pod angles (relative to the body, with the feedback noise), HFOV, chi flags."""
        return self._feedback

    @property
    def detections(self) -> tuple[Detection, ...]:
        """Detections of the latest frame (taken at :attr:`t_s`)."""
        return self._detections

    @property
    def uav_position_m(self) -> FloatArray:
        """VIO position of the UAV in L (its true position); a fresh array each tick."""
        return self._uav_pos

    @property
    def uav_attitude_rad(self) -> tuple[float, float, float]:
        """VIO (roll, pitch, yaw) of the body (R_L_B = Rz Ry Rx)."""
        return self._uav_att

    @property
    def laser_arrival(self) -> Arrival | None:
        """The latest laser return (None before the first)."""
        return self._laser

    @property
    def datalink_arrival(self) -> Arrival | None:
        """The latest datalink range report (None before the first)."""
        return self._datalink

    @property
    def usv_lidar_acquired(self) -> bool:
        """The USV's LiDAR flag as last received over the datalink."""
        return self._lidar_reported

    # ----------------------------------------------------------------------- truth
    @property
    def target_position_m(self) -> FloatArray:
        return np.array([*self._target_xy(self._t), 0.0])

    @property
    def target_velocity_m_s(self) -> FloatArray:
        """True (vx, vy) of the target now: its initial velocity turned by ``omega t``."""
        c, s = math.cos(self._target_turn * self._t), math.sin(self._target_turn * self._t)
        vx, vy = self._vel[TARGET_INDEX]
        return np.array([c * vx - s * vy, s * vx + c * vy])

    @property
    def usv_position_m(self) -> FloatArray:
        return np.array([self._usv_x, self._usv_y, 0.0])

    @property
    def usv_heading_rad(self) -> float:
        return self._usv_psi

    @property
    def usv_speed_m_s(self) -> float:
        return self._usv_speed

    @property
    def distance_usv_target_m(self) -> float:
        """Horizontal distance from the USV to the target (m)."""
        tx, ty = self._target_xy(self._t).tolist()
        return math.hypot(self._usv_x - tx, self._usv_y - ty)

    @property
    def vessel_positions_m(self) -> FloatArray:
        """(n, 3) true positions: target, USV, then the traffic of the scenario."""
        return self._pos.copy()

    @property
    def vessel_identities(self) -> tuple[Identity, ...]:
        return self._identities

    @property
    def pod_true(self) -> tuple[float, float, float]:
        """True (pitch, yaw, HFOV) of the pod's line of sight relative to the nominal body (rad)."""
        return self._pitch, self._yaw, math.exp(self._log_hfov)

    @property
    def pod_pitch_rad(self) -> float:
        """True pod pitch (down positive), see :attr:`pod_true`."""
        return self._pitch

    @property
    def pod_yaw_rad(self) -> float:
        """True pod yaw (left positive, wrapped), see :attr:`pod_true`."""
        return self._yaw

    @property
    def pod_hfov_rad(self) -> float:
        """True HFOV."""
        return math.exp(self._log_hfov)

    @property
    def faults(self) -> tuple[FaultSpec, ...]:
        """Every fault interval of the run (scheduled, random, forced), by start time."""
        return tuple(sorted(self._faults, key=lambda f: (f.t_start_s, f.kind.value)))

    def fault_active(self, kind: FaultKind | str) -> bool:
        """Whether a fault of ``kind`` holds at the current tick."""
        return self._active[FaultKind(kind)] >= 0

    # ----------------------------------------------------------------------- models
    def _target_xy(self, t: float) -> FloatArray:
        """The target's position at ``t`` (asked several times per tick: kept for the last t)."""
        cached = self._target_at
        if cached[0] != t:
            cached = self._target_at = (t, target_arc_xy_m(self._p0[TARGET_INDEX], self._vel[TARGET_INDEX],
                                                           self._target_turn, t))
        return cached[1]

    def _add_fault(self, f: FaultSpec) -> None:
        self._faults.append(f)
        self._timelines[f.kind].add(f.t_start_s, f.t_end_s)

    def _update_faults(self) -> None:
        t = self._t
        for kind, tl in self._timelines.items():
            idx = tl.active(t)
            if idx != self._active[kind]:
                log.debug("t=%.1f s: fault %s %s", t, kind.value, "starts" if idx >= 0 else "ends")
                self._active[kind] = idx

    def _link_up(self) -> bool:
        if self._active[FaultKind.DATALINK_GAP] >= 0:
            return False
        dx, dy, dz = self._usv_x - self._uav_pos[0], self._usv_y - self._uav_pos[1], self._uav_pos[2]
        return math.sqrt(dx * dx + dy * dy + dz * dz) <= self.params.datalink_max_range_m

    def _step_pod(self, dt: float) -> None:
        if self._cmd is None:
            return
        step = self._cmd_rate * dt
        dp = self._cmd_pitch - self._pitch
        self._pitch = self._cmd_pitch if abs(dp) <= step else self._pitch + math.copysign(step, dp)
        dy = float(wrap_angle_rad(self._cmd_yaw - self._yaw))
        self._yaw = self._cmd_yaw if abs(dy) <= step else float(wrap_angle_rad(self._yaw + math.copysign(step, dy)))
        zstep = self._zoom_rate * dt
        dz = self._cmd_log_hfov - self._log_hfov
        self._log_hfov = self._cmd_log_hfov if abs(dz) <= zstep else self._log_hfov + math.copysign(zstep, dz)
        tol = self.params.at_angle_tol_rad
        at_zoom = abs(math.exp(self._log_hfov - self._cmd_log_hfov) - 1.0) <= self.params.at_zoom_tol_fraction
        self._chi = (abs(self._cmd_pitch - self._pitch) <= tol,
                     abs(float(wrap_angle_rad(self._cmd_yaw - self._yaw))) <= tol, at_zoom)

    def _step_usv(self, dt: float) -> None:
        p = self.params
        guided = self._usv_cmd_heading is not None and self._t - self._usv_cmd_t <= p.usv_command_timeout_s
        if guided:
            assert self._usv_cmd_heading is not None
            err = float(wrap_angle_rad(self._usv_cmd_heading - self._usv_psi))
            d = err * -math.expm1(-dt / p.usv_heading_tau_s)
            lim = p.usv_turn_rate_max_rad_s * dt
            d = min(max(d, -lim), lim)
            self._usv_psi = float(wrap_angle_rad(self._usv_psi + d))
            target_speed = self.scenario.usv_cruise_speed_m_s
        else:
            target_speed = 0.0
        self._usv_speed += (target_speed - self._usv_speed) * -math.expm1(-dt / p.usv_speed_tau_s)
        self._usv_x += self._usv_speed * math.cos(self._usv_psi) * dt
        self._usv_y += self._usv_speed * math.sin(self._usv_psi) * dt
        if not self._lidar_true and self.distance_usv_target_m <= p.lidar_range_m:
            self._lidar_true = True
            log.debug("t=%.1f s: USV within LiDAR range of the target", self._t)

    def _sense(self) -> None:
        """UAV pose, pod feedback, one camera frame, and the 1 Hz laser and datalink reports."""
        p = self.params
        rng = self._rng
        n = self._n
        z = rng.standard_normal(self._n_normal)
        un = rng.random(self._n_uniform)
        t = self._t
        # UAV hover jitter; VIO reports the true pose
        uav = self._uav_base + p.uav_position_jitter_m * z[0:3]
        sa = p.uav_attitude_jitter_rad
        roll, pitch_b, yaw_b = sa * float(z[3]), sa * float(z[4]), p.uav_heading_rad + sa * float(z[5])
        self._uav_pos = uav
        self._uav_att = (roll, pitch_b, yaw_b)
        # stabilised pod: gimbal angles that keep the commanded line of sight in L
        pitch_g, yaw_g, R = stabilised_gimbal((roll, pitch_b, yaw_b), p.uav_heading_rad, self._pitch, self._yaw)
        # feedback: gimbal angles + the paper's bearing noise (+ an outlier-bearing offset)
        fb_pitch = pitch_g + p.noise.elevation_sigma_rad * float(z[6])
        fb_yaw = yaw_g + p.noise.azimuth_sigma_rad * float(z[7])
        oi = self._active[FaultKind.OUTLIER_BEARING]
        if oi >= 0:
            dpo, dyo = self._outlier_offset(oi)
            fb_pitch += dpo
            fb_yaw += dyo
        hfov = math.exp(self._log_hfov)
        at_p, at_y, at_z = self._chi
        self._feedback = PodFeedback(fb_pitch, float(wrap_angle_rad(fb_yaw)), hfov, at_p, at_y, at_z)
        # vessels in the camera frame
        pos = self._pos
        pos[:, :2] = self._p0 + self._vel * t
        if self._target_turn != 0.0:
            pos[TARGET_INDEX, :2] = self._target_xy(t)
        pos[USV_INDEX, 0] = self._usv_x
        pos[USV_INDEX, 1] = self._usv_y
        pc = (pos - uav) @ R  # row i: R^T (p_i - p_uav)
        self._detections = self._detect(pc, hfov, z[10:].reshape(4, n), un[: 4 * n].reshape(4, n), un[4 * n :])
        if t >= self._next_laser_t - _EPS_T:
            self._next_laser_t = max(self._next_laser_t + self._laser_period, t + _EPS_T)
            self._fire_laser(pc, float(z[8]))
        if t >= self._next_datalink_t - _EPS_T:
            self._next_datalink_t = max(self._next_datalink_t + self._datalink_period, t + _EPS_T)
            self._report_datalink(float(z[9]))

    def _outlier_offset(self, idx: int) -> tuple[float, float]:
        off = self._outlier_offsets.get(idx)
        if off is None:
            p = self.params
            mag = self._rng.uniform(p.outlier_offset_min_rad, p.outlier_offset_max_rad)
            ang = self._rng.uniform(-math.pi, math.pi)
            off = (mag * math.sin(ang), mag * math.cos(ang))
            self._outlier_offsets[idx] = off
        return off

    def _detect(self, pc: FloatArray, hfov: float, zn: FloatArray, un: FloatArray,
                fa: FloatArray) -> tuple[Detection, ...]:
        """Detector output of one frame; ``zn`` (4, n) normals, ``un`` (4, n) and ``fa`` (6,) uniforms."""
        if self._active[FaultKind.DETECTOR_DROPOUT] >= 0:
            return ()
        hidden = USV_INDEX if self._active[FaultKind.VISUAL_LOSS] >= 0 else None
        return detect_frame(pc, hfov, self._aspect, self._lengths, self._identities, self.params, zn, un, fa, hidden)

    def _fire_laser(self, pc: FloatArray, noise: float) -> None:
        p = self.params
        if self._cmd is None or not self._cmd.laser_on or not all(self._chi):
            return
        if self._active[FaultKind.LASER_NO_RETURN] >= 0:
            return
        true_m = laser_true_range_m(pc, self._lengths, p)
        if true_m is not None:
            r = true_m + p.noise.range_sigma_m * noise
            seq = self._laser.seq + 1 if self._laser is not None else 1
            self._laser = Arrival(seq, self._t, r)

    def _report_datalink(self, noise: float) -> None:
        if not self._link_up():
            return
        self._lidar_reported = self._lidar_true
        d = self._pos[USV_INDEX] - self._uav_pos
        r = math.sqrt(float(d @ d)) + self.params.noise.range_sigma_m * noise
        q = self.params.noise.datalink_quantum_m
        if q > 0:
            r = round(r / q) * q
        seq = self._datalink.seq + 1 if self._datalink is not None else 1
        self._datalink = Arrival(seq, self._t, float(r))
