"""The base an image error is added to: the frame's command while the pod is at it (its flags, or
its noisy reported angles within a tolerance), else where the pod reports it is."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from auslun_core.observation import Detection, Identity, Observation, PodCommand, PodFeedback
from auslun_core.supervision.pointing import SupervisorParams, align_command, frame_base

DEG = math.pi / 180
P = SupervisorParams()
CMD = PodCommand(1.0 * DEG, 2.0 * DEG, 2.4 * DEG, 20 * DEG)


def _obs(pitch: float, yaw: float, at: bool) -> Observation:
    fb = PodFeedback(pitch, yaw, 2.4 * DEG, at, at, True)
    return Observation(1.0, np.array([0.0, 0.0, 60.0]), (0.0, 0.0, 0.0), fb, (), None, None, False, True)


def test_a_pod_that_never_reports_itself_still_corrects_on_its_command_within_the_tolerance() -> None:
    # an ArduPilot-style gimbal moving every step: flags false, angles 1.5 deg off by hover noise
    assert frame_base(_obs(2.5 * DEG, 0.6 * DEG, at=False), CMD, P) is CMD
    assert frame_base(_obs(9.0 * DEG, 0.5 * DEG, at=True), CMD, P) is CMD  # its own flags say so
    slewing = frame_base(_obs(9.0 * DEG, 2.0 * DEG, at=False), CMD, P)  # 8 deg off: still slewing
    assert (slewing.pitch_rad, slewing.yaw_rad, slewing.hfov_rad) == (9.0 * DEG, 2.0 * DEG, CMD.hfov_rad)
    first = frame_base(_obs(3.0 * DEG, 4.0 * DEG, at=True), None, P)  # no command yet: the feedback
    assert (first.pitch_rad, first.yaw_rad) == (3.0 * DEG, 4.0 * DEG)
    across = PodCommand(0.0, math.pi - 0.01, CMD.hfov_rad, CMD.max_rate_rad_s)
    assert frame_base(_obs(0.0, -math.pi + 0.01, at=False), across, P) is across  # yaw wraps


@given(st.floats(-2.9, 2.9), st.floats(-2.9, 2.9))
def test_noise_in_the_reported_angles_never_reaches_the_command(noise_p_deg: float, noise_y_deg: float) -> None:
    """A centred target on a 2.4-deg FOV: whatever the reported angles' noise (within the
    tolerance), the next command is the previous one; the noise does not move the pod."""
    det = Detection(Identity.TARGET, 0.95, 0.0, 0.0, 0.05)
    obs = _obs(CMD.pitch_rad + noise_p_deg * DEG, CMD.yaw_rad + noise_y_deg * DEG, at=False)
    out = align_command(obs, det, CMD, P.target_box_band, False, P)
    assert math.isclose(out.pitch_rad, CMD.pitch_rad, abs_tol=1e-12)
    assert math.isclose(out.yaw_rad, CMD.yaw_rad, abs_tol=1e-12)
