"""Visual-loss recovery of the USV (eqs. fov_expansion, spiral_scan).

On loss, the last valid pod command (theta_p0, theta_y0, phi_h0) is stored and the FOV is
expanded, phi' = min(phi_max, kappa phi_h0).  If that does not bring the USV back within
``expansion_hold_s``, the pod runs the sinusoidal spiral around the stored direction

    theta_p(t) = theta_p0 + A_p t sin(2 pi t / T_scan)
    theta_y(t) = theta_y0 + A_y t cos(2 pi t / T_scan)

with t counted from the start of the spiral and each command rate-limited to
``rate_limit_rad_s`` from the previous one.  Pure: time comes in as an argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auslun_core.params import (
    FOV_EXPANSION,
    PITCH_ENVELOPE_RATE_RAD_S,
    RECOVERY_RATE_LIMIT_RAD_S,
    RECOVERY_SCAN_PERIOD_S,
    YAW_ENVELOPE_RATE_RAD_S,
)


@dataclass(frozen=True)
class RecoveryParams:
    """Recovery parameters (paper's parameter table, :mod:`auslun_core.params`; radians and seconds).

    Attributes:
        fov_expansion: kappa.
        scan_period_s: T_scan.
        pitch_envelope_rate_rad_s: A_p, growth rate of the pitch envelope.
        yaw_envelope_rate_rad_s: A_y, growth rate of the yaw envelope.
        rate_limit_rad_s: theta dot max, the largest pod angle change per second.
        expansion_hold_s: time at the expanded FOV before the spiral starts.
    """

    fov_expansion: float = FOV_EXPANSION
    scan_period_s: float = RECOVERY_SCAN_PERIOD_S
    pitch_envelope_rate_rad_s: float = PITCH_ENVELOPE_RATE_RAD_S
    yaw_envelope_rate_rad_s: float = YAW_ENVELOPE_RATE_RAD_S
    rate_limit_rad_s: float = RECOVERY_RATE_LIMIT_RAD_S
    expansion_hold_s: float = 2.0

    def __post_init__(self) -> None:
        if not self.fov_expansion >= 1.0:
            raise ValueError(f"fov_expansion: must be >= 1, got {self.fov_expansion!r}")
        for name in ("scan_period_s", "rate_limit_rad_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("pitch_envelope_rate_rad_s", "yaw_envelope_rate_rad_s", "expansion_hold_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")


def expanded_hfov(hfov0_rad: float, hfov_max_rad: float, kappa: float) -> float:
    """eq. fov_expansion: min(phi_max, kappa phi_0)."""
    return min(hfov_max_rad, kappa * hfov0_rad)


def spiral_offsets(t_s: float, p: RecoveryParams) -> tuple[float, float]:
    """(pitch, yaw) offsets of eq. spiral_scan at spiral time ``t_s`` (rad)."""
    w = 2.0 * math.pi * t_s / p.scan_period_s
    return p.pitch_envelope_rate_rad_s * t_s * math.sin(w), p.yaw_envelope_rate_rad_s * t_s * math.cos(w)


@dataclass
class RecoveryScan:
    """One recovery episode: FOV expansion, then the rate-limited spiral.

    Args:
        t0_s: time the loss was declared.
        pitch0_rad, yaw0_rad, hfov0_rad: last valid pod command.
        hfov_max_rad: widest HFOV of the pod.
        params: recovery parameters.
    """

    t0_s: float
    pitch0_rad: float
    yaw0_rad: float
    hfov0_rad: float
    hfov_max_rad: float
    params: RecoveryParams

    def __post_init__(self) -> None:
        self._last = (self.pitch0_rad, self.yaw0_rad)
        self._t_last = self.t0_s

    @property
    def hfov_rad(self) -> float:
        return expanded_hfov(self.hfov0_rad, self.hfov_max_rad, self.params.fov_expansion)

    def phase(self, t_s: float) -> str:
        return "expand" if t_s - self.t0_s < self.params.expansion_hold_s else "spiral"

    def command(self, t_s: float, centre_rad: tuple[float, float] | None = None) -> tuple[float, float, float]:
        """Pod (pitch, yaw, hfov) at ``t_s`` (call with non-decreasing times).

        ``centre_rad`` moves the spiral's centre (e.g. to the tracker's predicted direction of
        a moving USV); by default it is the stored last valid direction.
        """
        p = self.params
        c_pitch, c_yaw = centre_rad if centre_rad is not None else (self.pitch0_rad, self.yaw0_rad)
        ts = t_s - self.t0_s - p.expansion_hold_s
        if ts <= 0:
            target = (c_pitch, c_yaw)
        else:
            dp, dy = spiral_offsets(ts, p)
            target = (c_pitch + dp, c_yaw + dy)
        max_step = p.rate_limit_rad_s * max(t_s - self._t_last, 0.0)
        out = tuple(a + max(-max_step, min(max_step, b - a)) for a, b in zip(self._last, target, strict=True))
        self._last = (out[0], out[1])
        self._t_last = t_s
        return out[0], out[1], self.hfov_rad
