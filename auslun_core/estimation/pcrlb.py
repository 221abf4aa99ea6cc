"""Posterior Cramer-Rao lower bound (PCRLB) of the bearing-range tracking problem.

For linear Gaussian dynamics and additive Gaussian measurement noise the Fisher information
obeys (Tichavsky et al. 1998)

    J_{k+1} = (Q + F J_k^-1 F^T)^-1 + H_{k+1}^T R^-1 H_{k+1},

with H evaluated at the true state: the covariance recursion of a filter linearised at the
truth.  Frames contribute exactly the measurement rows the schedule would fuse (none,
bearing-only, or bearing-range); injected outlier frames contribute nothing (they carry no
information under the model).  The quantized datalink range enters with its uniform
quantization variance.  J_0^-1 is the estimator's own initial covariance evaluated at the
true measurement of the first fused frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from auslun_core.estimation import model
from auslun_core.estimation.tracker import BearingObservation, TrackerParams, initial_state
from auslun_core.types import FloatArray


def pcrlb(
    truth_x: FloatArray,
    observations: Sequence[BearingObservation],
    rows: Sequence[tuple[int, ...] | None],
    params: TrackerParams,
) -> FloatArray:
    """Bound covariances (n, 6, 6), NaN before the first fused frame.

    Args:
        truth_x: true states [x, y, z, vx, vy, vz] per frame.
        observations: the frames (time, UAV pose, camera rotation).
        rows: per frame, the measurement rows fused (``model.FULL``, ``model.BEARING_ONLY``)
            or None.
        params: noise, quantization modelling and process noise of the estimator.
    """
    n = len(observations)
    out = np.full((n, 6, 6), np.nan)
    noise = params.noise
    R = noise.R(params.quantized)
    P: FloatArray | None = None
    t_prev = 0.0
    for k, (obs, r) in enumerate(zip(observations, rows, strict=True)):
        x = truth_x[k]
        if P is None:
            if r is None or r != model.FULL:
                continue
            z = model.measure(x, obs.uav_position_m, obs.R_L_C)
            ideal = BearingObservation(obs.t_s, obs.uav_position_m, obs.R_L_C, float(z[1]), float(z[2]), True, 1.0,
                                       0.0, 0.0)
            _, P = initial_state(ideal, float(z[0]), params)
            P = _fuse(P, x, obs, (3,), R)
            out[k] = P
            t_prev = obs.t_s
            continue
        dt = obs.t_s - t_prev
        F = model.transition(dt)
        P = F @ P @ F.T + model.process_noise(dt, noise.accel_sigma_m_s2)
        if r is not None:
            P = _fuse(P, x, obs, r, R)
        out[k] = P
        t_prev = obs.t_s
    return out


def _fuse(P: FloatArray, x: FloatArray, obs: BearingObservation, rows: tuple[int, ...], R: FloatArray) -> FloatArray:
    H = model.jacobian(x, obs.uav_position_m, obs.R_L_C)[list(rows)]
    Rr = R[np.ix_(rows, rows)]
    J = np.linalg.inv(P) + H.T @ np.linalg.solve(Rr, H)
    Pn = np.linalg.inv(J)
    return np.asarray(0.5 * (Pn + Pn.T))
