"""A seeded simulator of the bearing-range measurement chain: a vessel seen by the pod of a
fixed-hover UAV, with the paper's noise, datalink quantization, detection dropouts and
outlier bearings.  It writes logs in the form ``auslun estimate`` reads (one row per camera
frame, see :mod:`auslun_core.measlog`) plus the truth columns used for evaluation.

Every random draw uses the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from auslun_core.camera import vfov_from_hfov
from auslun_core.estimation.model import NoiseParams
from auslun_core.frames import R_L_C, wrap_angle_rad
from auslun_core.params import (
    ASPECT_RATIO,
    CENTRE_TOLERANCE,
    CONFIDENCE_MIN,
    HFOV_MAX_RAD,
    HFOV_MIN_RAD,
    RANGE_RATE_HZ,
    UAV_POSITION_M,
)
from auslun_core.types import FloatArray

Motion = Literal["straight", "curved", "stationary"]


@dataclass(frozen=True)
class ChainParams:
    """Simulated measurement chain (defaults from the paper's parameter table, :mod:`auslun_core.params`,
    where it has one).

    Attributes:
        duration_s: length of a run.
        frame_rate_hz, range_rate_hz: camera and range rates.
        uav_altitude_m: hover altitude.
        uav_jitter_m, uav_attitude_jitter_rad: hover motion (the logged pose is the true pose).
        vessel_length_m: apparent-size reference for the zoom (box width fraction ~0.1).
        box_width_fraction: the zoom keeps the vessel at this fraction of the image width.
        pod_lag_s: time constant of the pod following the vessel.
        pointing_sigma_rad: tracking error of the pod command.
        pixel_sigma: noise of the normalised tracking point (image units).
        detection_prob: per-frame detection probability outside dropouts.
        low_confidence_prob: a detection with confidence below tau_c.
        dropout_rate_hz, dropout_duration_s: bursts of missed detections.
        outlier_rate_hz, outlier_duration_s, outlier_offset_rad: bursts of outlier bearings
            (wrong object, pod-feedback glitch), offset by 1-2 x outlier_offset_rad.
        range_gap_prob: probability that a range sample does not arrive.
        range_gap_rate_hz, range_gap_duration_s: bursts of lost range samples (a datalink
            outage); 0 rate: none.
        range_outlier_prob: a delivered range is an outlier, off by 40-200 m either way
            (multipath, a stale relay, a wrong return); 0: none.
        laser_max_range_m: the laser returns only within this range.
        noise: measurement noise (sigma_alpha, sigma_epsilon in the pod-angle feedback,
            sigma_rho, datalink quantum).
    """

    duration_s: float = 150.0
    frame_rate_hz: float = 10.0
    range_rate_hz: float = RANGE_RATE_HZ
    uav_altitude_m: float = UAV_POSITION_M[2]
    uav_jitter_m: float = 0.05
    uav_attitude_jitter_rad: float = math.radians(0.05)
    vessel_length_m: float = 6.0
    box_width_fraction: float = 0.1
    pod_lag_s: float = 0.8
    pointing_sigma_rad: float = math.radians(0.3)
    pixel_sigma: float = 0.003
    detection_prob: float = 0.97
    low_confidence_prob: float = 0.03
    dropout_rate_hz: float = 1.0 / 60.0
    dropout_duration_s: float = 2.0
    outlier_rate_hz: float = 1.0 / 45.0
    outlier_duration_s: float = 1.5
    outlier_offset_rad: float = math.radians(3.0)
    range_gap_prob: float = 0.05
    range_gap_rate_hz: float = 0.0
    range_gap_duration_s: float = 8.0
    range_outlier_prob: float = 0.0
    laser_max_range_m: float = 3000.0
    noise: NoiseParams = field(default_factory=NoiseParams)


@dataclass(frozen=True)
class SimulatedRun:
    """Log columns (see :mod:`auslun_core.measlog`) and truth.

    Attributes:
        columns: the log, one array per column, one row per frame.
        truth_xyz_m, truth_v_m_s: true vessel position and velocity per frame.
        outlier: frames whose bearing came from the wrong object.
        motion: trajectory kind; source: "laser" or "datalink".
        range_outlier: frames whose range is an outlier (``range_outlier_prob``); None: none.
    """

    columns: dict[str, FloatArray]
    truth_xyz_m: FloatArray
    truth_v_m_s: FloatArray
    outlier: NDArray[np.bool_]
    motion: str
    source: str
    range_outlier: NDArray[np.bool_] | None = None


def _trajectory(rng: np.random.Generator, motion: Motion, n: int, dt: float,
                r_lo: float, r_hi: float, start_m: tuple[float, float] | None = None) -> tuple[FloatArray, FloatArray]:
    """A vessel track whose range from the UAV stays within [r_lo, r_hi], starting within
    ``start_m`` (default: the band without its outer 15 % on each side)."""
    s_lo, s_hi = start_m if start_m is not None else (r_lo + 0.15 * (r_hi - r_lo), r_hi - 0.15 * (r_hi - r_lo))
    for _ in range(1000):
        r0 = rng.uniform(s_lo, s_hi)
        b0 = rng.uniform(math.radians(-60), math.radians(60))
        p0 = np.array([r0 * math.cos(b0), r0 * math.sin(b0)])
        if motion == "stationary":
            xy = np.repeat(p0[None, :], n, axis=0)
            return np.column_stack([xy, np.zeros(n)]), np.zeros((n, 3))
        speed = rng.uniform(2.0, 6.0)
        heading = rng.uniform(-math.pi, math.pi)
        omega = 0.0 if motion == "straight" else rng.choice([-1, 1]) * math.radians(rng.uniform(0.5, 2.0))
        t = np.arange(n) * dt
        hd = heading + omega * t
        if omega == 0.0:
            x = p0[0] + speed * math.cos(heading) * t
            y = p0[1] + speed * math.sin(heading) * t
        else:
            x = p0[0] + speed / omega * (np.sin(hd) - math.sin(heading))
            y = p0[1] - speed / omega * (np.cos(hd) - math.cos(heading))
        r = np.hypot(x, y)
        b = np.arctan2(y, x)
        if r.min() >= r_lo and r.max() <= r_hi and np.all(np.abs(b) < math.radians(80)):
            v = np.column_stack([speed * np.cos(hd), speed * np.sin(hd), np.zeros(n)])
            return np.column_stack([x, y, np.zeros(n)]), v
    raise RuntimeError("could not draw a trajectory within the range band")


def _bursts(rng: np.random.Generator, n: int, dt: float, rate_hz: float, duration_s: float) -> NDArray[np.bool_]:
    mask = np.zeros(n, bool)
    starts = np.flatnonzero(rng.random(n) < rate_hz * dt)
    width = max(1, int(round(duration_s / dt)))
    for s in starts:
        mask[s : s + width] = True
    return mask


def _pod_pointing(rng: np.random.Generator, p: ChainParams, rel: FloatArray, att: FloatArray,
                  dt: float) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """True pod (pitch, yaw) relative to the body and the settled flag per frame.

    The line of sight (local frame) follows the noisy direction to the vessel with a
    first-order lag; the stabilised gimbal takes out the body attitude."""
    n = len(rel)
    true_yaw = np.arctan2(rel[:, 1], rel[:, 0])
    true_pitch = np.arctan2(-rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))
    alpha_f = dt / (p.pod_lag_s + dt)
    look_yaw = np.empty(n)
    look_pitch = np.empty(n)
    cmd_noise = rng.normal(0.0, p.pointing_sigma_rad, (n, 2))
    look_yaw[0], look_pitch[0] = true_yaw[0], true_pitch[0]
    for k in range(1, n):
        look_yaw[k] = look_yaw[k - 1] + alpha_f * wrap_angle_rad(true_yaw[k] + cmd_noise[k, 0] - look_yaw[k - 1])
        look_pitch[k] = look_pitch[k - 1] + alpha_f * (true_pitch[k] + cmd_noise[k, 1] - look_pitch[k - 1])
    pod_yaw = look_yaw - att[:, 2]
    pod_pitch = look_pitch - att[:, 1]
    rate = np.concatenate([[0.0], np.hypot(np.diff(look_yaw), np.diff(look_pitch)) / dt])
    return pod_pitch, pod_yaw, rate < math.radians(0.5)


def _zoom(p: ChainParams, rng_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(HFOV, VFOV) per frame: the vessel at ``box_width_fraction`` of the width, within the pod's limits."""
    hfov = 2 * np.arctan(p.vessel_length_m / (2 * p.box_width_fraction * rng_m))
    hfov = np.clip(hfov, HFOV_MIN_RAD, HFOV_MAX_RAD)
    vfov = np.array([vfov_from_hfov(h, ASPECT_RATIO) for h in hfov])
    return hfov, vfov


def _camera_angles(rel: FloatArray, pod_pitch: FloatArray, pod_yaw: FloatArray,
                   att: FloatArray) -> tuple[FloatArray, FloatArray]:
    """True camera-frame (azimuth, elevation) of the vessel per frame."""
    n = len(rel)
    alpha = np.empty(n)
    eps = np.empty(n)
    for k in range(n):
        R = R_L_C(pod_pitch[k], pod_yaw[k], att[k, 0], att[k, 1], att[k, 2])
        pc = R.T @ rel[k]
        alpha[k] = math.atan2(pc[1], pc[0])
        eps[k] = -math.atan2(pc[2], pc[0])
    return alpha, eps


def _pod_feedback(rng: np.random.Generator, p: ChainParams, pod_pitch: FloatArray, pod_yaw: FloatArray,
                  dt: float) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Logged pod (pitch, yaw) with the paper's bearing noise, and the outlier-burst frames
    (bearings off by several sigma: feedback glitch, wrong object)."""
    n = len(pod_pitch)
    nz = p.noise
    log_yaw = pod_yaw + rng.normal(0.0, nz.azimuth_sigma_rad, n)
    log_pitch = pod_pitch + rng.normal(0.0, nz.elevation_sigma_rad, n)
    outlier = _bursts(rng, n, dt, p.outlier_rate_hz, p.outlier_duration_s)
    if outlier.any():
        mag = rng.uniform(1.0, 2.0, n) * p.outlier_offset_rad
        ang = rng.uniform(-math.pi, math.pi, n)
        log_yaw[outlier] += (mag * np.cos(ang))[outlier]
        log_pitch[outlier] += (mag * np.sin(ang))[outlier]
    return log_pitch, log_yaw, outlier


def _detections(rng: np.random.Generator, p: ChainParams, u_true: FloatArray, v_true: FloatArray,
                dt: float) -> tuple[NDArray[np.bool_], FloatArray]:
    """Detected frames (outside dropout bursts, in the image) and their confidence (NaN: none)."""
    n = len(u_true)
    dropout = _bursts(rng, n, dt, p.dropout_rate_hz, p.dropout_duration_s)
    det = (~dropout) & (rng.random(n) < p.detection_prob) & (np.abs(u_true) <= 1) & (np.abs(v_true) <= 1)
    conf = np.where(rng.random(n) < p.low_confidence_prob, rng.uniform(0.5, CONFIDENCE_MIN, n),
                    rng.uniform(CONFIDENCE_MIN, 1.0, n))
    return det, np.where(det, conf, np.nan)


def _ranges(rng: np.random.Generator, p: ChainParams, source: str, rng_m: FloatArray,
            ok_for_laser: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """(datalink, laser) range per frame at ``range_rate_hz`` (NaN: none): the datalink's noisy
    and quantized, the laser's noisy, on the frames ``ok_for_laser`` only and within its range;
    and the frames whose delivered range is an outlier."""
    n = len(rng_m)
    nz = p.noise
    every = max(1, int(round(p.frame_rate_hz / p.range_rate_hz)))  # one frame in frame_rate / range_rate
    range_frame = (np.arange(n) % every == 0) & (rng.random(n) >= p.range_gap_prob)
    if p.range_gap_rate_hz > 0:  # drawn only when enabled: the default chain's draws are unchanged
        range_frame &= ~_bursts(rng, n, 1.0 / p.frame_rate_hz, p.range_gap_rate_hz, p.range_gap_duration_s)
    datalink = np.full(n, np.nan)
    laser = np.full(n, np.nan)
    if source == "datalink":
        noisy = rng_m + rng.normal(0.0, nz.range_sigma_m, n)
        off = _range_outliers(rng, p, n)
        q = nz.datalink_quantum_m
        datalink = np.where(range_frame, np.round((noisy + off) / q) * q if q > 0 else noisy + off, np.nan)
        delivered = range_frame
    else:
        delivered = range_frame & ok_for_laser & (rng_m <= p.laser_max_range_m)
        noisy = rng_m + rng.normal(0.0, nz.range_sigma_m, n)
        off = _range_outliers(rng, p, n)
        laser = np.where(delivered, noisy + off, np.nan)
    return datalink, laser, delivered & (off != 0)


def _range_outliers(rng: np.random.Generator, p: ChainParams, n: int) -> FloatArray:
    """Per-frame range offsets: 0, or with ``range_outlier_prob`` +-40-200 m (no draw when 0)."""
    if p.range_outlier_prob <= 0:
        return np.zeros(n)
    hit = rng.random(n) < p.range_outlier_prob
    off = rng.uniform(40.0, 200.0, n) * rng.choice([-1.0, 1.0], n)
    return np.where(hit, off, 0.0)


def simulate_run(
    rng: np.random.Generator,
    *,
    motion: Motion = "straight",
    source: Literal["laser", "datalink"] = "datalink",
    params: ChainParams | None = None,
    range_band_m: tuple[float, float] = (200.0, 1500.0),
    start_range_m: tuple[float, float] | None = None,
) -> SimulatedRun:
    """One seeded run of the measurement chain; the vessel stays within ``range_band_m`` of
    the UAV and starts within ``start_range_m`` (default: the band's middle 70 %)."""
    p = params or ChainParams()
    dt = 1.0 / p.frame_rate_hz
    n = int(round(p.duration_s * p.frame_rate_hz)) + 1
    t = np.arange(n) * dt
    truth, vel = _trajectory(rng, motion, n, dt, *range_band_m, start_m=start_range_m)
    uav = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, p.uav_altitude_m)])
    uav += rng.normal(0.0, p.uav_jitter_m, (n, 3))
    att = rng.normal(0.0, p.uav_attitude_jitter_rad, (n, 3))  # roll, pitch, yaw
    rel = truth - uav
    pod_pitch, pod_yaw, settled = _pod_pointing(rng, p, rel, att, dt)
    rng_m = np.linalg.norm(rel, axis=1)
    hfov, vfov = _zoom(p, rng_m)
    alpha, eps = _camera_angles(rel, pod_pitch, pod_yaw, att)
    # The image point is accurate to a few pixels; the bearing error of the paper (sigma_alpha,
    # sigma_epsilon) is in the pod-angle feedback, so it goes into the logged pod angles.
    u_true = -np.tan(alpha) / np.tan(hfov / 2)
    v_true = np.tan(eps) / np.tan(vfov / 2)
    u = np.clip(u_true + rng.normal(0.0, p.pixel_sigma, n), -1.0, 1.0)
    v = np.clip(v_true + rng.normal(0.0, p.pixel_sigma, n), -1.0, 1.0)
    meas_alpha = -np.arctan(u * np.tan(hfov / 2))  # eq. target_pixel_to_angles
    meas_eps = np.arctan(v * np.tan(vfov / 2))
    log_pitch, log_yaw, outlier = _pod_feedback(rng, p, pod_pitch, pod_yaw, dt)
    det, conf = _detections(rng, p, u_true, v_true, dt)
    centred = np.hypot(u_true, v_true) <= CENTRE_TOLERANCE
    datalink, laser, range_outlier = _ranges(rng, p, source, rng_m, settled & centred & ~outlier)
    deg = np.degrees
    columns = {
        "t": t, "frame": np.arange(n, dtype=float),
        "uav_x": uav[:, 0], "uav_y": uav[:, 1], "uav_z": uav[:, 2],
        "uav_roll_deg": deg(att[:, 0]), "uav_pitch_deg": deg(att[:, 1]), "uav_yaw_deg": deg(att[:, 2]),
        "pod_pitch_deg": deg(log_pitch), "pod_yaw_deg": deg(log_yaw),
        "hfov_deg": deg(hfov), "vfov_deg": deg(vfov),
        "det_valid": det.astype(float), "conf": conf,
        "u": np.where(det, u, np.nan), "v": np.where(det, v, np.nan),
        "az_deg": np.where(det, deg(meas_alpha), np.nan), "el_deg": np.where(det, deg(meas_eps), np.nan),
        "datalink_range_m": datalink, "laser_range_m": laser,
        "settled": settled.astype(float),
        "true_x": truth[:, 0], "true_y": truth[:, 1], "true_z": truth[:, 2],
    }
    return SimulatedRun(columns, truth, vel, outlier & det, motion, source,
                        range_outlier if range_outlier.any() else None)


def harsh_link_chain(base: ChainParams | None = None) -> ChainParams:
    """The harsh link of the ``harsh-far`` family of ``auslun bench estimate``: 20 % of the
    datalink ranges lost in bursts of about 8 s, 3 % of the delivered ranges outliers of
    +-40-200 m, 3 % of the frames with outlier bearings in 1.5 s bursts, 10 % of the
    detections below tau_c."""
    b = base or ChainParams()
    return replace(b, range_gap_rate_hz=1.0 / 40.0, range_gap_duration_s=8.0, range_outlier_prob=0.03,
                   outlier_rate_hz=0.02, outlier_duration_s=1.5, low_confidence_prob=0.10)
