"""Sensor models of the simulated world (:mod:`auslun_core.sim.world`), as functions of one
tick's geometry and the random numbers the world drew for it.

* Stabilised gimbal: the gimbal angles (relative to the jittering body) that keep the
  commanded line of sight in the local frame, and the true camera-to-local rotation.
* Detector: a vessel whose centre projects into the image is detected with probability
  ``min(logistic((w - w_50) / s), p_max)`` in its apparent width fraction
  ``w = L / (2 depth tan(H/2))``; identity confusion, box jitter, false alarms.
* Laser: the nearest vessel within the beam (and within range) returns.

Pure: the random numbers come in as arrays (the world draws them from its generator in a
fixed order), so the same draws give the same outputs.
"""

from __future__ import annotations

import math

import numpy as np

from auslun_core.frames import R_L_C, R_L_B_entries
from auslun_core.observation import Detection, Identity
from auslun_core.sim.world_params import WorldParams
from auslun_core.types import FloatArray

_CONFUSED_AS = {
    Identity.TARGET: (Identity.USV, Identity.OTHER),
    Identity.USV: (Identity.TARGET, Identity.OTHER),
    Identity.OTHER: (Identity.TARGET, Identity.USV),
}


def stabilised_gimbal(attitude_rad: tuple[float, float, float], heading_rad: float, pitch_rad: float,
                      yaw_rad: float) -> tuple[float, float, FloatArray]:
    """Gimbal (pitch, yaw) that keep the line of sight (``pitch_rad`` down, ``yaw_rad`` left of
    the nominal heading) whatever the body ``attitude_rad`` (roll, pitch, yaw), and the true
    R_L_C = R_L_B R_B_C (:func:`auslun_core.frames.R_L_C`)."""
    roll, pitch_b, yaw_b = attitude_rad
    yaw_l = heading_rad + yaw_rad
    cp = math.cos(pitch_rad)
    lx, ly, lz = math.cos(yaw_l) * cp, math.sin(yaw_l) * cp, -math.sin(pitch_rad)
    a0, a1, a2, b0, b1, b2, c0, c1, c2 = R_L_B_entries(roll, pitch_b, yaw_b)
    bx, by, bz = a0 * lx + b0 * ly + c0 * lz, a1 * lx + b1 * ly + c1 * lz, a2 * lx + b2 * ly + c2 * lz  # R_LB^T los
    horiz = math.hypot(bx, by)
    pitch_g = math.atan2(-bz, horiz)
    # within ~0.6 deg of nadir the gimbal yaw is singular: hold it, compensating the body yaw only
    yaw_g = math.atan2(by, bx) if horiz > 1e-2 else yaw_rad - (yaw_b - heading_rad)
    return pitch_g, yaw_g, R_L_C(pitch_g, yaw_g, roll, pitch_b, yaw_b)


def detect_frame(pc: FloatArray, hfov: float, aspect_ratio: float, lengths: FloatArray,
                 identities: tuple[Identity, ...], p: WorldParams, zn: FloatArray, un: FloatArray,
                 fa: FloatArray, visual_loss_index: int | None) -> tuple[Detection, ...]:
    """Detector output of one frame from the vessels' camera-frame positions ``pc`` (n, 3);
    ``zn`` (4, n) normals, ``un`` (4, n) and ``fa`` (6,) uniforms.  During a visual loss,
    ``visual_loss_index`` is the USV's index: its detections, and other boxes reported as the
    USV, are suppressed."""
    th = math.tan(0.5 * hfov)
    tv = th / aspect_ratio
    mid, scale, p_max = p.detect_width_mid_fraction, p.detect_width_scale_fraction, p.detect_prob_max
    visual_loss = visual_loss_index is not None
    # per vessel on plain floats: a handful of vessels, where numpy's per-call overhead on
    # arrays of that size costs more than the arithmetic
    un0, un1, un2, un3 = un.tolist()
    out: list[Detection] = []
    for i, ((x, y, zc), length) in enumerate(zip(pc.tolist(), lengths.tolist(), strict=True)):
        if x <= 1e-3 or i == visual_loss_index:
            continue
        u = -y / (x * th)
        v = -zc / (x * tv)
        if abs(u) > 1.0 or abs(v) > 1.0:
            continue
        w = length / (2.0 * x * th)
        if un0[i] >= min(1.0 / (1.0 + math.exp((mid - w) / scale)), p_max):
            continue
        ident = identities[i]
        if un1[i] < p.identity_confusion_prob:
            ident = _CONFUSED_AS[ident][0 if un2[i] < 0.5 else 1]
            conf = p.confused_confidence_min + (p.confused_confidence_max - p.confused_confidence_min) * un3[i]
            if visual_loss and ident is Identity.USV:
                continue
        else:
            conf = min(max(p.confidence_mean + p.confidence_sigma * float(zn[0, i]), 0.0), 1.0)
        out.append(Detection(
            identity=ident, confidence=float(conf),
            u=min(max(u + p.box_center_sigma * float(zn[1, i]), -1.0), 1.0),
            v=min(max(v + p.box_center_sigma * float(zn[2, i]), -1.0), 1.0),
            width=min(max(w * (1.0 + p.box_width_sigma_fraction * float(zn[3, i])), 1e-4), 1.0),
        ))
    if fa[0] < p.false_alarm_prob:
        out.append(_false_alarm(p, fa))
    return tuple(out)


def _false_alarm(p: WorldParams, fa: FloatArray) -> Detection:
    """A spurious box from the uniforms ``fa[1:6]``."""
    return Detection(
        identity=Identity.TARGET if fa[1] < 0.5 else Identity.OTHER,
        confidence=float(p.false_alarm_confidence_min
                         + (p.false_alarm_confidence_max - p.false_alarm_confidence_min) * fa[2]),
        u=float(2.0 * fa[3] - 1.0), v=float(2.0 * fa[4] - 1.0),
        width=float(p.false_alarm_width_min_fraction
                    + (p.false_alarm_width_max_fraction - p.false_alarm_width_min_fraction) * fa[5]),
    )


def laser_true_range_m(pc: FloatArray, lengths: FloatArray, p: WorldParams) -> float | None:
    """True range of the nearest vessel in the laser beam and within range (None: no return)."""
    ranges = np.sqrt(np.einsum("ij,ij->i", pc, pc))
    off_axis = np.arctan2(np.hypot(pc[:, 1], pc[:, 2]), pc[:, 0])
    beam = p.laser_beam_half_angle_rad
    if p.laser_hits_hull:
        beam = beam + np.arctan2(0.5 * lengths, ranges)
    ok = (off_axis < beam) & (ranges <= p.laser_max_range_m)
    return float(ranges[ok].min()) if ok.any() else None
