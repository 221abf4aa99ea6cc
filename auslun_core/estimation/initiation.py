"""Track integrity: how a track is started, and when the evidence says the track, not the
measurement, is wrong.

A single bearing-range frame can be an outlier (a datalink range off by 100 m, a bearing on
the wrong object): a track started on it, or kept against a run of correct ranges, runs away
while the bearings keep it confident.  Two roles, each on direct conversions of gated
bearing-range frames (eqs. target_camera_position, target_inertial_position):

* :class:`PairInitiator` starts a track only on mutually consistent frames: the newest
  conversion must agree with ``init_frames - 1`` earlier ones of the last ``window_s``;
* :class:`DivergenceMonitor` watches the ranges the innovation gate refuses while the
  bearings are still fused: ``ranges`` refused in a row that agree with each other mean the
  track has run away (one outlier burst does not agree with itself), and the track is started
  again from them, at most once per ``holdoff_s``.

Two conversions a and b agree when d = p_b - p_a passes the chi-square test (p = 0.999, 3
dof) against S = P_a + P_b + (v_max dt / 2)^2 I: their measurement covariances plus what a
vessel at the class's top speed ``v_max`` can move in between.

Pure: numpy and the estimation model only.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.gating import CHI2_999
from auslun_core.types import FloatArray


@dataclass(frozen=True)
class Conversion:
    """A gated bearing-range frame converted to a position in L.

    Attributes:
        t_s: frame time (s).
        position_m: converted position (m).
        cov_m2: its covariance J R J^T (m^2).
    """

    t_s: float
    position_m: FloatArray
    cov_m2: FloatArray


def convert(t_s: float, rho_m: float, alpha_rad: float, epsilon_rad: float, uav_position_m: FloatArray,
            R_L_C: FloatArray, R_meas: FloatArray) -> Conversion:
    """Direct conversion of one frame with its covariance; ``R_meas`` is the 3 x 3 covariance
    of (range, azimuth, elevation)."""
    pos = model.bearing_range_to_local(rho_m, alpha_rad, epsilon_rad, uav_position_m, R_L_C)
    J = model.conversion_jacobian(rho_m, alpha_rad, epsilon_rad, R_L_C)
    return Conversion(float(t_s), pos, J @ R_meas @ J.T)


def agree(a: Conversion, b: Conversion, max_speed_m_s: float) -> bool:
    """The two conversions can be the same vessel (module docstring)."""
    d = b.position_m - a.position_m
    motion = 0.5 * max_speed_m_s * abs(b.t_s - a.t_s)
    S = a.cov_m2 + b.cov_m2 + np.eye(3) * motion * motion
    return float(d @ np.linalg.solve(S, d)) <= CHI2_999[3]


class PairInitiator:
    """Starts a track on ``init_frames`` mutually consistent conversions within ``window_s``.

    Args:
        init_frames: conversions that must agree (1: the first gated frame starts the track,
            the paper's rule).
        window_s: how far back an earlier conversion may be (s).
        max_speed_m_s: the vessel class's top horizontal speed (m/s).
        min_separation_s: an earlier conversion vouches for the newest only if at least this
            much older (s): two frames inside one outlier burst agree with each other.
    """

    def __init__(self, init_frames: int, window_s: float, max_speed_m_s: float, min_separation_s: float = 0.0) -> None:
        self.init_frames = init_frames
        self.window_s = window_s
        self.max_speed_m_s = max_speed_m_s
        self.min_separation_s = min_separation_s
        self._recent: deque[Conversion] = deque(maxlen=16)

    def clear(self) -> None:
        self._recent.clear()

    def offer(self, c: Conversion, *, test: bool = True) -> bool:
        """Add ``c``; True when it agrees with enough earlier ones to start a track on it
        (then the history is cleared).  With ``test=False`` it is only remembered (a running
        track: the test is needed only when the track is to be started again)."""
        while self._recent and c.t_s - self._recent[0].t_s > self.window_s:
            self._recent.popleft()
        support = sum(agree(old, c, self.max_speed_m_s) for old in self._recent
                      if c.t_s - old.t_s >= self.min_separation_s)
        ok = test and support + 1 >= self.init_frames
        if ok:
            self._recent.clear()
        else:
            self._recent.append(c)
        return ok


class DivergenceMonitor:
    """Counts the ranges the innovation gate refuses while the bearings are fused, and says
    when they agree with each other: the track has run away (module docstring).

    Args:
        ranges: refused ranges in a row that must agree.
        window_s: how old the oldest of them may be (s).
        holdoff_s: no second divergence re-initialisation within this long (hysteresis).
        max_speed_m_s: the vessel class's top horizontal speed (m/s).
    """

    def __init__(self, ranges: int, window_s: float, holdoff_s: float, max_speed_m_s: float) -> None:
        self.ranges = ranges
        self.window_s = window_s
        self.holdoff_s = holdoff_s
        self.max_speed_m_s = max_speed_m_s
        self._refused: deque[Conversion] = deque(maxlen=max(ranges, 1))
        self.last_reinit_s = -np.inf

    def reset(self, t_s: float | None = None) -> None:
        """A range was fused (or the track was started again at ``t_s``): start counting anew."""
        self._refused.clear()
        if t_s is not None:
            self.last_reinit_s = t_s

    def refused(self, c: Conversion) -> str | None:
        """Record a refused range; the reason to start the track again from ``c``, or None
        (always None with ``ranges`` 0: the monitor is off)."""
        if self.ranges <= 0:
            return None
        while self._refused and c.t_s - self._refused[0].t_s > self.window_s:
            self._refused.popleft()
        self._refused.append(c)
        if len(self._refused) < self.ranges or c.t_s - self.last_reinit_s < self.holdoff_s:
            return None
        first = self._refused[0]
        if all(agree(first, later, self.max_speed_m_s) for later in list(self._refused)[1:]):
            span = c.t_s - first.t_s
            return (f"{len(self._refused)} ranges in {span:.0f} s refused by the track agree with each other: "
                    "the track had run away")
        return None


__all__ = ["Conversion", "DivergenceMonitor", "PairInitiator", "agree", "convert"]
