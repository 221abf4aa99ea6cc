"""Parameters of the simulated world (:mod:`auslun_core.sim.world`): pod, UAV, vessels,
detector, laser, datalink and random fault rates, with defaults from the paper's table
(:mod:`auslun_core.params`) where it has one."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from auslun_core.estimation.model import NoiseParams
from auslun_core.params import DATALINK_RANGE_M, RANGE_RATE_HZ, TARGET_LENGTH_M
from auslun_core.sim.faults import FaultRate, default_fault_rates


@dataclass(frozen=True)
class WorldParams:
    """Simulated world (defaults from the paper's parameter table where it has one).

    Attributes:
        pod_max_rate_rad_s: hardware slew limit per axis.
        zoom_full_range_s: time from the widest to the narrowest HFOV (constant rate in ln HFOV);
            HFOV limits and aspect ratio come from the mission's pod.
        pod_pitch_min_rad, pod_pitch_max_rad: pitch limits (down positive).
        pod_initial_pitch_rad, pod_initial_yaw_rad: pod angles at t = 0 (HFOV: the widest).
        at_angle_tol_rad: chi_p, chi_y tolerance.
        at_zoom_tol_fraction: chi_phi tolerance, relative to the commanded HFOV.
        noise: sigma_alpha, sigma_epsilon (pod-angle feedback), sigma_rho (laser and datalink),
            datalink quantum.
        outlier_offset_min_rad, outlier_offset_max_rad: feedback offset of an outlier-bearing
            fault (one offset per fault interval, random direction).
        uav_position_jitter_m, uav_attitude_jitter_rad: hover jitter per tick and axis.
        uav_heading_rad: nominal body yaw (the body x axis, counter-clockwise from +x).
        target_length_m, usv_length_m: vessel lengths (traffic lengths are in the scenario).
        usv_heading_tau_s, usv_turn_rate_max_rad_s: first-order heading response, rate limit.
        usv_speed_tau_s: first-order speed response.
        usv_command_timeout_s: without a navigation command for longer, the USV slows to a stop.
        detect_width_mid_fraction: apparent width at which the detection probability is 0.5.
        detect_width_scale_fraction: logistic scale of the detection probability in w.
        detect_prob_max: ceiling of the detection probability.
        confidence_mean, confidence_sigma: N(mean, sigma) confidence of a correct detection.
        identity_confusion_prob: a detection reports a wrong identity...
        confused_confidence_min, confused_confidence_max: ... with U(min, max) confidence.
        box_center_sigma: jitter of the box centre (normalised image units).
        box_width_sigma_fraction: relative jitter of the box width.
        false_alarm_prob: a spurious box per frame (identity OTHER or TARGET)...
        false_alarm_confidence_min, false_alarm_confidence_max: ... with U(min, max) confidence...
        false_alarm_width_min_fraction, false_alarm_width_max_fraction: ... and U(min, max) width.
        laser_rate_hz, laser_max_range_m: return rate and maximum range.
        laser_beam_half_angle_rad: a vessel is in the beam when the angle between the optical
            axis and its centre is below this...
        laser_hits_hull: ... plus its angular half-length atan(L / 2 / range) when True.
        datalink_rate_hz, datalink_max_range_m: range report rate and link range.
        lidar_range_m: the USV reports LiDAR acquisition once this close (horizontally) to the target.
        random_faults: seeded random fault processes (on top of the scenario's schedule), drawn
            over the scenario's duration.
    """

    pod_max_rate_rad_s: float = math.radians(20.0)
    zoom_full_range_s: float = 4.0
    pod_pitch_min_rad: float = math.radians(-30.0)
    pod_pitch_max_rad: float = math.radians(90.0)
    pod_initial_pitch_rad: float = math.radians(5.0)
    pod_initial_yaw_rad: float = 0.0
    at_angle_tol_rad: float = math.radians(0.02)
    at_zoom_tol_fraction: float = 0.005
    noise: NoiseParams = field(default_factory=NoiseParams)
    outlier_offset_min_rad: float = math.radians(3.0)
    outlier_offset_max_rad: float = math.radians(6.0)
    uav_position_jitter_m: float = 0.05
    uav_attitude_jitter_rad: float = math.radians(0.05)
    uav_heading_rad: float = 0.0
    target_length_m: float = TARGET_LENGTH_M
    usv_length_m: float = 6.0
    usv_heading_tau_s: float = 3.0
    usv_turn_rate_max_rad_s: float = math.radians(10.0)
    usv_speed_tau_s: float = 5.0
    usv_command_timeout_s: float = 5.0
    detect_width_mid_fraction: float = 0.06
    detect_width_scale_fraction: float = 0.01
    detect_prob_max: float = 0.98
    confidence_mean: float = 0.95
    confidence_sigma: float = 0.03
    identity_confusion_prob: float = 0.01
    confused_confidence_min: float = 0.6
    confused_confidence_max: float = 0.9
    box_center_sigma: float = 0.003
    box_width_sigma_fraction: float = 0.05
    false_alarm_prob: float = 0.002
    false_alarm_confidence_min: float = 0.5
    false_alarm_confidence_max: float = 0.9
    false_alarm_width_min_fraction: float = 0.02
    false_alarm_width_max_fraction: float = 0.3
    laser_rate_hz: float = RANGE_RATE_HZ
    laser_max_range_m: float = 3000.0
    laser_beam_half_angle_rad: float = math.radians(0.05)
    laser_hits_hull: bool = False
    datalink_rate_hz: float = RANGE_RATE_HZ
    datalink_max_range_m: float = DATALINK_RANGE_M
    lidar_range_m: float = 50.0
    random_faults: tuple[FaultRate, ...] = field(default_factory=default_fault_rates)

    def __post_init__(self) -> None:
        positive = ("pod_max_rate_rad_s", "zoom_full_range_s", "at_angle_tol_rad", "at_zoom_tol_fraction",
                    "usv_length_m", "target_length_m", "usv_heading_tau_s", "usv_turn_rate_max_rad_s",
                    "usv_speed_tau_s", "usv_command_timeout_s", "detect_width_mid_fraction",
                    "detect_width_scale_fraction", "laser_rate_hz", "laser_max_range_m", "laser_beam_half_angle_rad",
                    "datalink_rate_hz", "datalink_max_range_m", "lidar_range_m", "false_alarm_width_max_fraction")
        non_negative = ("outlier_offset_min_rad", "uav_position_jitter_m", "uav_attitude_jitter_rad",
                        "confidence_sigma", "box_center_sigma", "box_width_sigma_fraction",
                        "false_alarm_width_min_fraction")
        probabilities = ("detect_prob_max", "confidence_mean", "identity_confusion_prob", "confused_confidence_min",
                         "confused_confidence_max", "false_alarm_prob", "false_alarm_confidence_min",
                         "false_alarm_confidence_max")
        finite = ("pod_pitch_min_rad", "pod_pitch_max_rad", "pod_initial_pitch_rad", "pod_initial_yaw_rad",
                  "outlier_offset_max_rad", "uav_heading_rad")
        for name in positive:
            _require(name, getattr(self, name), lambda v: v > 0, "a finite number > 0")
        for name in non_negative:
            _require(name, getattr(self, name), lambda v: v >= 0, "a finite number >= 0")
        for name in probabilities:
            _require(name, getattr(self, name), lambda v: 0 <= v <= 1, "a number in [0, 1]")
        for name in finite:
            _require(name, getattr(self, name), lambda v: True, "a finite number")
        for lo, hi in (("pod_pitch_min_rad", "pod_initial_pitch_rad"), ("pod_initial_pitch_rad", "pod_pitch_max_rad"),
                       ("outlier_offset_min_rad", "outlier_offset_max_rad"),
                       ("confused_confidence_min", "confused_confidence_max"),
                       ("false_alarm_confidence_min", "false_alarm_confidence_max"),
                       ("false_alarm_width_min_fraction", "false_alarm_width_max_fraction")):
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(f"{lo}: must not exceed {hi} ({getattr(self, hi)!r}), got {getattr(self, lo)!r}")
        if not all(isinstance(r, FaultRate) for r in self.random_faults):
            raise ValueError("random_faults: expected FaultRate items")


def _require(name: str, value: float, ok: Callable[[float], bool], what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or not ok(value):
        raise ValueError(f"{name}: must be {what}, got {value!r}")
