"""Target-relative USV guidance (eqs. navigation_vector, navigation_heading).

    n_{v->t} = p_t - p_v,    psi_n = atan2(n_y, n_x)

The estimate covariances are carried along: the target and USV tracks are independent, so
cov(n) = P_t + P_v (position blocks), and the heading sigma follows by linearisation,
sigma_psi^2 = J cov(n)_xy J^T with J = [-n_y, n_x] / |n_xy|^2.  Radians, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auslun_core.types import FloatArray


@dataclass(frozen=True)
class NavigationCommand:
    """What the UAV sends to the USV, with how certain it is.

    Attributes:
        t_s: time of the estimates it was made from.
        vector_m: n_{v->t} in the local frame (m).
        heading_rad: psi_n, counter-clockwise from +x (east).
        distance_m: horizontal |n|.
        covariance_m2: 3 x 3 covariance of ``vector_m``.
        heading_sigma_rad: 1-sigma uncertainty of the heading.
    """

    t_s: float
    vector_m: FloatArray
    heading_rad: float
    distance_m: float
    covariance_m2: FloatArray
    heading_sigma_rad: float

    @property
    def distance_sigma_m(self) -> float:
        n = self.vector_m[:2]
        d = float(np.hypot(*n))
        if d == 0:
            return math.inf
        u = n / d
        return math.sqrt(max(float(u @ self.covariance_m2[:2, :2] @ u), 0.0))


def navigation_command(
    t_s: float, p_target_m: FloatArray, P_target: FloatArray, p_usv_m: FloatArray, P_usv: FloatArray
) -> NavigationCommand:
    """Build the command from the target and USV position estimates and their 3 x 3
    covariances (eqs. navigation_vector, navigation_heading)."""
    n = np.asarray(p_target_m, dtype=float)[:3] - np.asarray(p_usv_m, dtype=float)[:3]
    cov = np.asarray(P_target, dtype=float)[:3, :3] + np.asarray(P_usv, dtype=float)[:3, :3]
    heading = math.atan2(float(n[1]), float(n[0]))
    d2 = float(n[0] ** 2 + n[1] ** 2)
    if d2 > 0:
        J = np.array([-n[1], n[0]]) / d2
        sigma = math.sqrt(max(float(J @ cov[:2, :2] @ J), 0.0))
    else:
        sigma = math.pi
    return NavigationCommand(float(t_s), n, heading, math.sqrt(d2), cov, sigma)
