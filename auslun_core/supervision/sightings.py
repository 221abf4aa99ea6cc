"""What the camera sees of the two vessels beside the one the pod is on: whether the USV may be
in the laser beam aimed at the target, and which target detection in a frame on the USV is the
target's (pure geometry on an observation and the tracks' estimates)."""

from __future__ import annotations

import math

import numpy as np

from auslun_core.camera import angles_to_pixel, vfov_from_hfov, width_fraction
from auslun_core.estimation import NoiseParams
from auslun_core.estimation.track import TrackEstimate
from auslun_core.observation import Detection, Identity, Observation
from auslun_core.supervision.pointing import SupervisorParams
from auslun_core.types import FloatArray


def usv_in_beam(obs: Observation, R_L_C: FloatArray, usv: TrackEstimate | None, target: TrackEstimate | None,
                tol: float, p: SupervisorParams, laser_range_m: float | None = None,
                noise: NoiseParams | None = None) -> bool:
    """The laser spot may be on the USV: its estimate, carried to this frame at its
    velocity, nearer than the target's, falls within ``tol`` of the image centre widened by
    its 3-sigma position, half its length and 3 bearing sigmas (the frame's camera rotation
    comes from the pod-angle feedback, whose noise at a narrow zoom is a good part of the
    view; ``noise``: the target track's), and the return is at its range (within the same
    region and 3 range sigmas).

    Found on a drifting target the USV approached along the line of sight: its detection
    flickered, the returns from it passed the "no other vessel at the centre" test on the
    frames it was missed, and four of them in a row restarted the target track on the USV
    (Yas, seed 74; drifting bay, seed 97: 2.9 km out, the handoff 55 m off).  The range
    keeps what the direction alone would drop: a USV 250 m out on the azimuth of a target
    2 km out is not where the return comes from (taking it for being there dropped every
    laser return of three revisits: bay, seed 97).  Without ``laser_range_m`` a USV that
    would show at twice the detectable width is taken for not there (not seen)."""
    seen = _usv_seen(obs, R_L_C, usv, p)
    if seen is None:
        return False  # none, not tracked lately (a stale estimate says nothing of where it is), or not in view
    u, v, rng, sigma = seen
    t = target
    if t is not None and t.valid and rng > float(np.linalg.norm(t.x[:3] - obs.uav_position_m)) + 3 * sigma:
        return False  # behind the target: the spot reaches the target first
    hfov = obs.pod.hfov_rad
    region = 3 * sigma + 0.5 * p.usv_length_m
    bearing_sigma = 0.0 if noise is None else max(noise.azimuth_sigma_rad, noise.elevation_sigma_rad)
    if math.hypot(u, v) > tol + math.tan(region / rng + 3.0 * bearing_sigma) / math.tan(0.5 * hfov):
        return False  # not on the beam's direction
    if laser_range_m is not None:
        return abs(laser_range_m - rng) <= region + 3.0 * (0.0 if noise is None else noise.range_sigma_m)
    # it would show at twice the detectable size: not seen, it is not there
    return width_fraction(p.usv_length_m, rng, hfov) < 2.0 * p.min_width_fraction


def _in_image(obs: Observation, R_L_C: FloatArray, x: float, y: float, z: float,
              p: SupervisorParams) -> tuple[float, float, float] | None:
    """Where a point of L shows in this frame: its image position (u, v) and its range from
    the camera; None behind it.  On floats (every frame in GUIDE)."""
    px, py, pz = obs.uav_position_m.tolist()
    dx, dy, dz = x - px, y - py, z - pz
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = R_L_C.tolist()
    xc = a0 * dx + b0 * dy + c0 * dz  # p_C = R_L_C^T (x - p_u)
    if xc <= 0:
        return None
    yc = a1 * dx + b1 * dy + c1 * dz
    zc = a2 * dx + b2 * dy + c2 * dz
    hfov = obs.pod.hfov_rad
    u, v = angles_to_pixel(math.atan2(yc, xc), -math.atan2(zc, xc), hfov, vfov_from_hfov(hfov, p.aspect_ratio))
    return u, v, math.sqrt(xc * xc + yc * yc + zc * zc)


def _usv_now(obs: Observation, usv: TrackEstimate | None, p: SupervisorParams) -> tuple[FloatArray, float] | None:
    """The USV's estimate carried to the frame at its velocity (on the water) and its sigma
    grown by its velocity's over that time; None without a recent estimate."""
    e = usv
    if e is None or not e.valid or obs.t_s - e.t_s > p.usv_loss_timeout_s:
        return None
    dt = max(obs.t_s - e.t_s, 0.0)
    at = np.array([e.x[0] + e.x[3] * dt, e.x[1] + e.x[4] * dt, 0.0])
    return at, e.position_sigma_m + dt * math.sqrt(max(float(e.P[3, 3] + e.P[4, 4]), 0.0))


def _usv_seen(obs: Observation, R_L_C: FloatArray, usv: TrackEstimate | None,
              p: SupervisorParams) -> tuple[float, float, float, float] | None:
    """Where the USV's recent estimate, carried to the frame (:func:`_usv_now`), shows in it:
    (u, v, range, its sigma); None without one, or behind the camera."""
    carried = _usv_now(obs, usv, p)
    if carried is None:
        return None
    at, sigma = carried
    ax, ay, az = at.tolist()
    seen = _in_image(obs, R_L_C, ax, ay, az, p)
    return None if seen is None else (*seen, sigma)


def return_beyond_usv(obs: Observation, R_L_C: FloatArray, usv: TrackEstimate | None, det: Detection,
                      laser_range_m: float, p: SupervisorParams, noise: NoiseParams) -> bool:
    """The USV detected near the image centre did not return ``laser_range_m``: its track
    (recent, carried to the frame) projects onto that detection (within its 3-sigma region,
    half its length and 3 bearing sigmas) and puts it at a range the return misses by more than
    that region and 3 range sigmas.  A return from the USV would be at the USV's range; one
    from beyond it is the vessel behind (a USV guided along the line of sight to the target sits
    in front of it for the last minutes of the approach, and every revisit's return was dropped
    for it: turning bay, seed 602, the handoff 16 m off).  False when that cannot be told: no
    recent track, or one that does not place the USV at this detection."""
    seen = _usv_seen(obs, R_L_C, usv, p)
    if seen is None:
        return False
    u, v, rng, sigma = seen
    hfov = obs.pod.hfov_rad
    region = 3.0 * sigma + 0.5 * p.usv_length_m
    bearing_sigma = max(noise.azimuth_sigma_rad, noise.elevation_sigma_rad)
    if math.hypot(det.u - u, det.v - v) > math.tan(region / rng + 3.0 * bearing_sigma) / math.tan(0.5 * hfov):
        return False  # the track does not say this detection is the USV
    return abs(laser_range_m - rng) > region + 3.0 * noise.range_sigma_m


def target_near(obs: Observation, R_L_C: FloatArray, est: TrackEstimate, p: SupervisorParams,
                noise: NoiseParams, *, carry: bool = False) -> Detection | None:
    """The confident target detection nearest the estimate's image position, within its
    3-sigma region plus half the target's length and 3 bearing sigmas (None if there is
    none).  ``carry``: the estimate is first carried to the frame's time at its velocity
    (an estimate a fraction of a second old; its sigma is kept)."""
    dets = [d for d in obs.detections if d.identity is Identity.TARGET and d.confidence >= p.confidence_min]
    if not dets:
        return None
    x0, x1, x2, v0, v1, v2 = est.x.tolist()
    dt = obs.t_s - est.t_s
    if carry and dt > 0:
        x0, x1, x2 = x0 + v0 * dt, x1 + v1 * dt, x2 + v2 * dt
    seen = _in_image(obs, R_L_C, x0, x1, x2, p)
    if seen is None:
        return None
    u, v, rng = seen
    hfov = obs.pod.hfov_rad
    n = noise  # the pod-angle feedback carries the bearing noise
    angle = math.atan((3.0 * est.position_sigma_m + 0.5 * p.target_length_m) / rng) \
        + 3.0 * max(n.azimuth_sigma_rad, n.elevation_sigma_rad)
    radius = math.tan(angle) / math.tan(0.5 * hfov)
    best = min(dets, key=lambda d: math.hypot(d.u - u, d.v - v))
    return best if math.hypot(best.u - u, best.v - v) <= radius else None


__all__ = ["return_beyond_usv", "target_near", "usv_in_beam"]
