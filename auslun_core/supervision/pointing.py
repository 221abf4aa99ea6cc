"""How the supervisor points the pod: its parameters, the line of sight and bearing of a
detection, image-centre alignment (eq. pod_alignment_command) with zoom by box width, pointing
at a region, the datalink-range ring sweep, and the history of issued commands.

Pure functions of an observation and the parameters; radians, metres, seconds.  Pod angles:
pitch positive down, yaw positive left, relative to the body; yaw of the world counter-clockwise
from +x (ENU).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from auslun_core import params as P
from auslun_core.camera import (
    bearing_range_to_camera,
    hfov_from_vfov,
    pixel_to_angles,
    vfov_from_hfov,
    widest_hfov_rad,
)
from auslun_core.estimation import BearingObservation
from auslun_core.frames import R_L_C, wrap_angle_rad
from auslun_core.observation import Detection, Observation, PodCommand
from auslun_core.supervision.recovery import RecoveryParams
from auslun_core.supervision.revisit import RevisitParams
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class SupervisorParams:
    """Supervisor parameters (paper's table where it has them; radians, metres, seconds).

    Attributes:
        dock_xy_m: centre of the USV dock region in L.
        dock_radius_m: its radius.
        usv_length_m, target_length_m: nominal lengths (zoom when pointing at the dock).
        confidence_min: tau_c.
        target_loss_timeout_s, usv_loss_timeout_s: T_loss,t and T_loss,v.
        target_range_timeout_s: TRACK_TARGET without a single laser-gated update for this long
            means the laser finds nothing where the detector sees the target: a false target
            (glint, a look-alike).  Its line of sight is excluded from target detections for the
            rest of the search pass and the remaining plan resumes.
        false_target_radius_rad: smallest angular radius of such an exclusion (it is at least
            half the HFOV of the tracking view).
        target_box_band, usv_box_band: box width fractions the zoom keeps.
        alignment_gain: g of theta* = theta_cmd + g alpha per tick.
        base_tol_rad: the pod's reported angles within this of the frame's command: the
            correction is added to the command, not to the (noisy) feedback (see
            :func:`align_command`).
        confirm_updates, confirm_sigma_m: what confirms the target.
        recovery: FOV expansion and spiral parameters.
        recovery_timeout_s: local recovery gives up after this long.
        recovery_track_speed_sigma_m_s: a USV track whose horizontal speed sigma exceeds this
            (m/s) when the USV is lost does not steer the recovery's spiral: it was restarted
            just before the loss and its velocity is still its prior (0 within 4 m/s); the
            last navigation command (its heading at the cruise speed) does instead (corridor
            seed 30: a bearing re-initialisation 0.6 s before the forced visual loss, a spiral
            that stood still for 60 s while the USV sailed on).
        recovery_refused_detections: a USV track that refused this many of the USV's
            detections since it last fused one does not steer the recovery (the pod, aligned
            on them, knew better): half a second at 10 Hz, more than a detection taken while
            slewing and fewer than a track dragged off by an outlier burst refuses.
        handoff_hold_s: HANDOFF lasts this long before DONE.
        pod_rate_rad_s: pod slew rate.
        acquire_point_s: ACQUIRE_USV points at the dock / predicted USV for this long, then
            sweeps the admissible sector (yaw_center_rad +- yaw_span_rad / 2) at the range the
            datalink reports, at HFOV / in_view_time_s.
        hfov_min_rad, hfov_max_rad, aspect_ratio: camera limits.
        usv_cruise_speed_m_s: the USV's cruise speed, which the intercept point assumes
            (mission file, ``vessels``).
        revisit: when and how long the pod revisits the target during GUIDE.
        hold_both_in_view: in GUIDE, when the USV and the target fit in one view that keeps
            both detectable (the target's box at least ``min_width_fraction`` of the image
            width, gamma_w of the planner), aim between them and zoom out to hold both, so
            that the target's bearing is fused on every frame it is seen; entered when the
            view needs at most 90 % of the widest allowed HFOV, left beyond it (hysteresis).
        min_width_fraction: gamma_w, the target's least box width fraction for detection.
        target_in_passing: in GUIDE, a target detection near the target's prediction (the pod
            on the USV) is a bearing of the target; they are fused as their mean every
            ``passing_fusion_s``, at a guidance refresh.
        passing_fusion_s: how often those bearings are fused (1 s: as accurate as at every
            0.5 s refresh on the drifting campaigns, at half the target filter's cycles).
        guide_refresh_s: in GUIDE, how often the intercept command is recomputed, whether the
            USV and the target fit one view is judged, and the target's bearings seen in
            passing are fused as their mean (with the pod on the USV, the target's prediction
            is refreshed at this rate; the USV's track fuses every frame; once both are held in
            one view, that view follows every frame).  2 Hz: what a guidance datalink
            carries, with the USV moving 1.5 m between commands hundreds of metres long; at
            every frame this made the mission loop about 1.2 times slower.
        designation_wait_s: an operator's designation waits this long for a detection of its
            identity within its box's radius, then is dropped.
        designation_hold_s: once matched, detections of that identity are taken only within
            the designated direction (followed frame to frame) for this long.
        designation_pose_sigma_rad: the pod's pointing feedback noise (per axis, the paper's
            sigma_alpha = sigma_epsilon).  The designated direction is taken in one frame's pose
            and each detection's in its own, so a detection of the same vessel differs from it by
            about sqrt(2) times this per axis: the match radius is the box's radius and two
            such sigmas added in quadrature (2.0 deg at 0.71 deg), or a detection of the
            designated vessel would miss a box drawn tight around it (seen on the MAVLink video
            link: 0.8 deg off a 1.0 deg box).  Two, not three: a vessel 2.5 deg from the
            designated one stays out (the supervisor test's decoy, 30 m off at 700 m); within
            the radius only the nearest detection is taken.
        manual_rate_hold_s: in MANUAL, the operator's rates apply for this long after the
            command that gave them (a dead man's hold: a console that stops sending stops the pod).
    """

    dock_xy_m: tuple[float, float] = (60.0, -30.0)
    dock_radius_m: float = 15.0
    usv_length_m: float = 6.0
    target_length_m: float = P.TARGET_LENGTH_M
    confidence_min: float = P.CONFIDENCE_MIN
    target_loss_timeout_s: float = P.TARGET_LOSS_TIMEOUT_S
    target_range_timeout_s: float = 30.0
    false_target_radius_rad: float = math.radians(1.0)
    usv_loss_timeout_s: float = P.USV_LOSS_TIMEOUT_S
    target_box_band: tuple[float, float] = P.TARGET_BOX_BAND
    usv_box_band: tuple[float, float] = P.USV_BOX_BAND
    alignment_gain: float = 0.6
    base_tol_rad: float = math.radians(3.0)
    confirm_updates: int = 10
    confirm_sigma_m: float = 3.0
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
    recovery_timeout_s: float = 60.0
    recovery_track_speed_sigma_m_s: float = 1.5
    recovery_refused_detections: int = 5
    handoff_hold_s: float = 2.0
    pod_rate_rad_s: float = math.radians(20.0)
    acquire_point_s: float = 10.0
    yaw_center_rad: float = 0.0
    yaw_span_rad: float = P.YAW_SPAN_RAD
    in_view_time_s: float = P.IN_VIEW_TIME_S
    hfov_min_rad: float = P.HFOV_MIN_RAD
    hfov_max_rad: float = P.HFOV_MAX_RAD
    aspect_ratio: float = P.ASPECT_RATIO
    usv_cruise_speed_m_s: float = P.USV_CRUISE_SPEED_M_S
    revisit: RevisitParams = field(default_factory=RevisitParams)
    hold_both_in_view: bool = True
    min_width_fraction: float = P.MIN_WIDTH_FRACTION
    target_in_passing: bool = True
    guide_refresh_s: float = 0.5
    passing_fusion_s: float = 1.0
    designation_wait_s: float = 3.0
    designation_hold_s: float = 5.0
    designation_pose_sigma_rad: float = P.AZIMUTH_SIGMA_RAD
    manual_rate_hold_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("target_loss_timeout_s", "usv_loss_timeout_s", "recovery_timeout_s",
                     "recovery_track_speed_sigma_m_s", "confirm_sigma_m", "target_range_timeout_s",
                     "false_target_radius_rad", "usv_cruise_speed_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if not (isinstance(self.recovery_refused_detections, int) and self.recovery_refused_detections >= 1):
            raise ValueError(f"recovery_refused_detections: must be an integer >= 1, got "
                             f"{self.recovery_refused_detections!r}")
        if not self.guide_refresh_s >= 0:
            raise ValueError(f"guide_refresh_s: must be >= 0, got {self.guide_refresh_s!r}")
        if not self.passing_fusion_s >= 0:
            raise ValueError(f"passing_fusion_s: must be >= 0, got {self.passing_fusion_s!r}")
        if not 0 < self.alignment_gain <= 1:
            raise ValueError(f"alignment_gain: must be in (0, 1], got {self.alignment_gain!r}")
        for name in ("target_box_band", "usv_box_band"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi <= 1:
                raise ValueError(f"{name}: need 0 < low < high <= 1, got {(lo, hi)!r}")


def line_of_sight_L(obs: Observation, det: Detection, aspect_ratio: float) -> FloatArray:
    """Unit vector in L toward a detection's box centre (eqs. target_pixel_to_angles, R_L_C)."""
    roll, pitch, yaw = obs.uav_attitude_rad
    vfov = vfov_from_hfov(obs.pod.hfov_rad, aspect_ratio)
    alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
    d = R_L_C(obs.pod.pitch_rad, obs.pod.yaw_rad, roll, pitch, yaw) @ bearing_range_to_camera(1.0, alpha, eps)
    return np.asarray(d / np.linalg.norm(d), dtype=float)


def camera_rotation(obs: Observation) -> FloatArray:
    """R_L_C of the frame: the UAV attitude times the pod angles of its feedback."""
    roll, pitch, yaw = obs.uav_attitude_rad
    return R_L_C(obs.pod.pitch_rad, obs.pod.yaw_rad, roll, pitch, yaw)


def bearing_observation(obs: Observation, det: Detection | None, aspect_ratio: float,
                        R: FloatArray | None = None) -> BearingObservation:
    """The estimator's input for one frame: the camera rotation R_L_C (``R``, if the caller has
    it already), the detection's angles (NaN without one), the pod's settled flag and the ranges
    that arrived with the frame."""
    if R is None:
        R = camera_rotation(obs)
    if det is None:
        return BearingObservation(obs.t_s, obs.uav_position_m, R, math.nan, math.nan, False, 0.0, math.nan,
                                  math.nan, obs.pod.settled, obs.laser_range_m, obs.datalink_range_m)
    vfov = vfov_from_hfov(obs.pod.hfov_rad, aspect_ratio)
    alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
    return BearingObservation(obs.t_s, obs.uav_position_m, R, alpha, eps, True, det.confidence, det.u, det.v,
                              obs.pod.settled, obs.laser_range_m, obs.datalink_range_m)



def frame_base(obs: Observation, base: PodCommand | None, p: SupervisorParams) -> PodCommand:
    """What an image error of this frame is relative to: the command the frame was taken under
    while the pod is at it, else where the pod is (its feedback).

    "At it" is the pod's own flags, or its reported angles within ``base_tol_rad`` of the
    command: a pod that turns by each frame's small correction never reports itself still (an
    ArduPilot-style gimbal moves every step at its top rate), and the reported angles carry
    the hover's noise (degrees), so a base taken from them at every frame would put that noise
    into each command: with a 2-deg FOV the target leaves the image.  Beyond the tolerance the
    pod is still slewing: the image error is then relative to where it is now, which only the
    feedback knows (integrating on the command would wind up while the pod lags)."""
    if base is not None:
        if obs.pod.at_pitch and obs.pod.at_yaw:
            return base
        if (abs(obs.pod.pitch_rad - base.pitch_rad) <= p.base_tol_rad
                and abs(float(wrap_angle_rad(obs.pod.yaw_rad - base.yaw_rad))) <= p.base_tol_rad):
            return base
    return PodCommand(obs.pod.pitch_rad, obs.pod.yaw_rad, base.hfov_rad if base else obs.pod.hfov_rad,
                      p.pod_rate_rad_s)


def align_command(obs: Observation, det: Detection, base: PodCommand | None, band: tuple[float, float],
                  laser: bool, p: SupervisorParams) -> PodCommand:
    """eq. pod_alignment_command on the command the frame was taken under (the previous
    one unless the frame arrived late), zoom by box width band.  Correcting the command of
    the frame's own time keeps the loop stable whatever the video latency: corrections
    measured on frames in flight are not added up.  ``base`` is the command the frame was
    taken under (:meth:`CommandHistory.at`)."""
    base = frame_base(obs, base, p)
    vfov = vfov_from_hfov(obs.pod.hfov_rad, p.aspect_ratio)
    alpha, eps = pixel_to_angles(det.u, det.v, obs.pod.hfov_rad, vfov)
    g = p.alignment_gain
    hfov = base.hfov_rad
    lo, hi = band
    if det.width > 0 and math.hypot(det.u, det.v) < 0.3 and obs.pod.at_zoom and not lo <= det.width <= hi:
        aim = 0.5 * (lo + hi)
        hfov = 2 * math.atan(math.tan(obs.pod.hfov_rad / 2) * det.width / aim)
        hfov = min(max(hfov, p.hfov_min_rad), p.hfov_max_rad)
    return PodCommand(base.pitch_rad + g * eps, base.yaw_rad + g * alpha, hfov, p.pod_rate_rad_s, laser)


def point_at_command(obs: Observation, xy: FloatArray, radius_m: float, last: PodCommand | None,
                     p: SupervisorParams, laser: bool = False, length_m: float | None = None,
                     band: tuple[float, float] | None = None) -> PodCommand:
    """Point at a region of ``radius_m`` around ``xy`` (L, m) on the water, zoomed so that the
    region (or a vessel of ``length_m``, the USV by default, at the lower bound of its box-width
    ``band``) fills the view; the yaw stays continuous with the ``last`` command (no 360 deg
    turn)."""
    d = np.asarray(xy, dtype=float)[:2] - obs.uav_position_m[:2]
    rng = max(float(np.hypot(*d)), 1.0)
    yaw_abs = math.atan2(float(d[1]), float(d[0]))
    pitch = math.atan2(float(obs.uav_position_m[2]), rng)
    hfov_region = 2 * math.atan((radius_m + 10.0) / rng)
    length = p.usv_length_m if length_m is None else length_m
    lo = (p.usv_box_band if band is None else band)[0]
    hfov_box = 2 * math.atan(length / (2 * lo * rng))
    hfov = min(max(max(hfov_region, min(hfov_box, hfov_region * 3)), p.hfov_min_rad), p.hfov_max_rad)
    yaw_rel = yaw_abs - obs.uav_attitude_rad[2]
    base = last
    if base is not None:  # keep the command continuous (no 360 deg turn)
        yaw_rel = base.yaw_rad + math.remainder(yaw_rel - base.yaw_rad, 2 * math.pi)
    return PodCommand(pitch, yaw_rel, hfov, p.pod_rate_rad_s, laser)


@dataclass(frozen=True)
class BothInView:
    """How the USV and the target can share one view: the HFOV that holds both (``need_rad``)
    and the widest that keeps both detectable (``allowed_rad``), and the aim between them as
    camera angles of this frame (azimuth left, elevation down)."""

    need_rad: float
    allowed_rad: float
    alpha_rad: float
    epsilon_rad: float


def both_in_view(obs: Observation, usv: Detection, usv_range_m: float, target_m: FloatArray, target_sigma_m: float,
                 p: SupervisorParams, fill: float = 0.7, target: Detection | None = None,
                 R: FloatArray | None = None) -> BothInView | None:
    """The view that holds the USV (its detection, half its length around it) and the target
    (its estimate's 3-sigma region and half its length) within ``fill`` of the image half-sizes:
    aimed midway between them, as wide as that needs.  It is allowed while both stay detectable
    at their ranges: the target's box at least gamma_w (``min_width_fraction``) of the image
    width, the USV's at least the lower bound of its band.  The target's direction is its
    detection's when it is seen on this frame (``target``), else its estimate's (whose
    projection carries the pod's and the UAV's attitude errors).  None when the target is
    behind the camera."""
    hfov = obs.pod.hfov_rad
    vfov = vfov_from_hfov(hfov, p.aspect_ratio)
    a_u, e_u = pixel_to_angles(usv.u, usv.v, hfov, vfov)
    pc = (camera_rotation(obs) if R is None else R).T @ (np.asarray(target_m)[:3] - obs.uav_position_m)
    if pc[0] <= 0:
        return None
    r_t = float(np.linalg.norm(pc))
    r_u = max(usv_range_m, 1.0)
    if target is not None:
        a_t, e_t = pixel_to_angles(target.u, target.v, hfov, vfov)
    else:
        a_t, e_t = math.atan2(float(pc[1]), float(pc[0])), -math.atan2(float(pc[2]), float(pc[0]))
    margin = max(math.atan((3.0 * target_sigma_m + 0.5 * p.target_length_m) / r_t),
                 math.atan(0.5 * p.usv_length_m / r_u))
    half_a = 0.5 * abs(a_t - a_u) + margin
    half_e = 0.5 * abs(e_t - e_u) + margin
    need = max(2.0 * math.atan(math.tan(half_a) / fill),
               hfov_from_vfov(2.0 * math.atan(math.tan(half_e) / fill), p.aspect_ratio))
    allowed = min(widest_hfov_rad(p.target_length_m, r_t, p.min_width_fraction),
                  widest_hfov_rad(p.usv_length_m, r_u, p.usv_box_band[0]), p.hfov_max_rad)
    return BothInView(need, allowed, 0.5 * (a_t + a_u), 0.5 * (e_t + e_u))


def both_in_view_command(view: BothInView, usv: Detection, base: PodCommand | None, obs: Observation,
                         p: SupervisorParams) -> PodCommand:
    """Aim between the two (on the frame's command, as :func:`align_command`), zoomed to the
    view's need but never tighter than the USV's band would zoom (its box at the band's upper
    bound)."""
    base = frame_base(obs, base, p)
    hfov_usv = obs.pod.hfov_rad
    if usv.width > 0:  # the HFOV that would put the USV's box at the band's upper bound
        hfov_usv = 2 * math.atan(math.tan(obs.pod.hfov_rad / 2) * usv.width / p.usv_box_band[1])
    hfov = min(max(view.need_rad, hfov_usv, p.hfov_min_rad), view.allowed_rad)
    g = p.alignment_gain
    return PodCommand(base.pitch_rad + g * view.epsilon_rad, base.yaw_rad + g * view.alpha_rad, hfov,
                      p.pod_rate_rad_s, False)


def ring_sweep_command(obs: Observation, range_m: float, elapsed_s: float, p: SupervisorParams) -> PodCommand:
    """The USV was not where it was expected: sweep the admissible sector at the range the
    datalink reports, with an HFOV that still shows the USV at the lower box-width bound;
    ``elapsed_s`` is the time since the sweep started."""
    h = float(obs.uav_position_m[2])
    ground = math.sqrt(max(range_m * range_m - h * h, 1.0))
    pitch = math.atan2(h, ground)
    hfov = 2 * math.atan(p.usv_length_m / (2 * p.usv_box_band[0] * ground))
    hfov = min(max(hfov, p.hfov_min_rad), p.hfov_max_rad)
    half = 0.5 * p.yaw_span_rad
    rate = hfov / p.in_view_time_s
    lo, hi = p.yaw_center_rad - half, p.yaw_center_rad + half
    span = max(hi - lo, 1e-6)
    # a triangle wave over the sector, starting from the pod's current yaw
    phase = elapsed_s * rate
    k, r = divmod(phase, span)
    yaw_abs = lo + r if int(k) % 2 == 0 else hi - r
    return PodCommand(pitch, yaw_abs - obs.uav_attitude_rad[2], hfov, rate, False)


class CommandHistory:
    """Pod commands with the driver clock when each was issued: a late frame is corrected on the
    command it was taken under, not on the latest one (alignment stays stable whatever the
    video latency)."""

    def __init__(self, maxlen: int = 100) -> None:
        self._items: deque[tuple[float, PodCommand]] = deque(maxlen=maxlen)

    def append(self, clock_s: float, cmd: PodCommand) -> None:
        """Record ``cmd`` as issued at driver time ``clock_s``."""
        self._items.append((clock_s, cmd))

    def at(self, t_s: float) -> PodCommand | None:
        """The last command issued at or before driver time ``t_s`` (the one a frame taken at
        ``t_s`` was taken under); None if none is that old."""
        for t_issued, cmd in reversed(self._items):
            if t_issued <= t_s:
                return cmd
        return None


def hold_command(last: PodCommand | None, obs: Observation, rate_rad_s: float) -> PodCommand:
    """Hold the last command (laser off), or the pod where it is if there was none."""
    if last is not None:
        return PodCommand(last.pitch_rad, last.yaw_rad, last.hfov_rad, rate_rad_s, False)
    return PodCommand(obs.pod.pitch_rad, obs.pod.yaw_rad, obs.pod.hfov_rad, rate_rad_s, False)


__all__ = ["BothInView", "CommandHistory", "SupervisorParams", "align_command", "bearing_observation",
           "both_in_view", "both_in_view_command", "camera_rotation", "hold_command",
           "line_of_sight_L", "point_at_command", "ring_sweep_command"]
