"""Measurement logs (CSV, one row per camera frame) and estimate files.

Log columns (units in names, degrees at this edge, NaN or empty = no value):

    t, frame, uav_x, uav_y, uav_z, uav_roll_deg, uav_pitch_deg, uav_yaw_deg,
    pod_pitch_deg, pod_yaw_deg, hfov_deg, vfov_deg, det_valid, conf, u, v,
    az_deg, el_deg, datalink_range_m, laser_range_m

UAV attitude is body roll/pitch/yaw with R_L_B = Rz(yaw) Ry(pitch) Rx(roll), pitch positive
nose-down, yaw positive left; pod angles are gimbal angles relative to the body; az/el are
camera-frame azimuth (positive left) and elevation (positive down); a range column holds a
value only on the frame where that range arrived.  An optional ``settled`` column (0/1: pod
pitch, yaw and zoom at their commands) feeds the settling terms of the gates; without it
every frame counts as settled.  Optional ``true_x, true_y, true_z`` (simulated logs) let the
replay report its error.  Other columns are ignored.

Estimate files: ``t, x, y, z, vx, vy, vz, sigma_x, sigma_y, sigma_z, cov_xy, updated``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from auslun_core.estimation.track import BearingObservation, TrackEstimate
from auslun_core.frames import R_L_C
from auslun_core.types import FloatArray

REQUIRED = (
    "t", "frame", "uav_x", "uav_y", "uav_z", "uav_roll_deg", "uav_pitch_deg", "uav_yaw_deg",
    "pod_pitch_deg", "pod_yaw_deg", "hfov_deg", "vfov_deg", "det_valid", "conf", "u", "v",
    "az_deg", "el_deg", "datalink_range_m", "laser_range_m",
)
OPTIONAL = ("settled", "true_x", "true_y", "true_z")
ESTIMATE_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "sigma_x", "sigma_y", "sigma_z", "cov_xy", "updated")


class LogError(ValueError):
    """A malformed log; the message names the column or the line."""


def _num(text: str) -> float:
    s = text.strip()
    if s == "" or s.lower() in ("nan", "na", "none", "null"):
        return math.nan
    return float(s)


def read_log(source: str | Path | io.TextIOBase) -> dict[str, FloatArray]:
    """Read and validate a log; returns one float array per known column."""
    if isinstance(source, str | Path):
        try:
            fh: io.TextIOBase = open(source, newline="")  # noqa: SIM115
        except OSError as exc:
            raise LogError(f"file: cannot read {str(source)!r}: {exc.strerror or exc}") from exc
    else:
        fh = source
    with fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration as exc:
            raise LogError("file: empty (expected a header line)") from exc
        missing = [c for c in REQUIRED if c not in header]
        if missing:
            raise LogError(f"header: missing required column(s): {', '.join(missing)}")
        idx = {c: header.index(c) for c in REQUIRED + OPTIONAL if c in header}
        rows: dict[str, list[float]] = {c: [] for c in idx}
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) < len(header):
                raise LogError(f"line {line_no}: {len(row)} fields, the header has {len(header)}")
            for c, i in idx.items():
                try:
                    rows[c].append(_num(row[i]))
                except ValueError as exc:
                    raise LogError(f"line {line_no}, column {c}: not a number: {row[i]!r}") from exc
    cols = {c: np.asarray(v, dtype=float) for c, v in rows.items()}
    n = len(cols["t"])
    if n == 0:
        raise LogError("file: no data rows")
    for c in ("t", "uav_x", "uav_y", "uav_z", "uav_roll_deg", "uav_pitch_deg", "uav_yaw_deg",
              "pod_pitch_deg", "pod_yaw_deg", "hfov_deg", "vfov_deg"):
        bad = np.flatnonzero(~np.isfinite(cols[c]))
        if len(bad):
            raise LogError(f"line {int(bad[0]) + 2}, column {c}: must be a finite number")
    back = np.flatnonzero(np.diff(cols["t"]) < 0)
    if len(back):
        raise LogError(f"line {int(back[0]) + 3}, column t: time goes backwards")
    for c in ("hfov_deg", "vfov_deg"):
        bad = np.flatnonzero((cols[c] <= 0) | (cols[c] >= 180))
        if len(bad):
            raise LogError(f"line {int(bad[0]) + 2}, column {c}: must be in (0, 180) deg")
    return cols


def observations(cols: dict[str, FloatArray]) -> Iterator[BearingObservation]:
    """The log as estimator inputs (radians, rotation matrices)."""
    rad = math.radians
    n = len(cols["t"])
    settled = cols.get("settled")
    for k in range(n):
        R = R_L_C(rad(cols["pod_pitch_deg"][k]), rad(cols["pod_yaw_deg"][k]), rad(cols["uav_roll_deg"][k]),
                  rad(cols["uav_pitch_deg"][k]), rad(cols["uav_yaw_deg"][k]))
        az, el = cols["az_deg"][k], cols["el_deg"][k]
        det = bool(cols["det_valid"][k] >= 0.5) and math.isfinite(az) and math.isfinite(el)
        dl, la = cols["datalink_range_m"][k], cols["laser_range_m"][k]
        yield BearingObservation(
            t_s=float(cols["t"][k]),
            uav_position_m=np.array([cols["uav_x"][k], cols["uav_y"][k], cols["uav_z"][k]]),
            R_L_C=R,
            alpha_rad=rad(az) if det else math.nan,
            epsilon_rad=rad(el) if det else math.nan,
            detected=det,
            confidence=float(cols["conf"][k]) if math.isfinite(cols["conf"][k]) else 0.0,
            u=float(cols["u"][k]),
            v=float(cols["v"][k]),
            settled=bool(settled[k] >= 0.5) if settled is not None and math.isfinite(settled[k]) else True,
            laser_range_m=float(la) if math.isfinite(la) else None,
            datalink_range_m=float(dl) if math.isfinite(dl) else None,
        )


def write_log(path: str | Path, cols: dict[str, FloatArray], extra: Sequence[str] = ()) -> None:
    """Write a log with the required columns (plus ``settled`` and ``extra`` if present)."""
    names = list(REQUIRED) + list(dict.fromkeys(c for c in (*OPTIONAL, *extra) if c in cols))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for k in range(len(cols["t"])):
            w.writerow([_fmt(cols[c][k]) for c in names])


def estimate_row(est: TrackEstimate) -> list[float]:
    x, P = est.x, est.P
    if not est.valid:
        return [est.t_s] + [math.nan] * 10 + [float(est.updated)]
    sig = np.sqrt(np.maximum(np.diagonal(P)[:3], 0.0))
    return [est.t_s, *x[:6].tolist(), *sig.tolist(), float(P[0, 1]), float(est.updated)]


def write_estimates(path: str | Path, estimates: Sequence[TrackEstimate]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(ESTIMATE_COLUMNS)
        for e in estimates:
            row = estimate_row(e)
            w.writerow([_fmt(v) for v in row[:-1]] + [int(row[-1])])


def _fmt(v: float) -> str:
    return "nan" if not math.isfinite(v) else repr(float(v))
