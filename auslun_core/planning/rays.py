"""Per-bearing bookkeeping of the far-to-near ring construction of :mod:`auslun_core.planning.rings`.

Each ray of the :class:`~auslun_core.planning.polar.PolarProfile` keeps the farthest polygon
range it still has to show and the bottom edge of the ring that last swept it.  A ring is
built from :class:`Piece` s, bearing runs of rays flown with one pitch and one HFOV:

* the HFOV of a ray is the widest that keeps the nominal target at >= gamma_w of the image
  width at the ray's farthest remaining point (eq. detection_constraint, with the slant range
  as the depth bound), quantised to the pod's zoom steps;
* the image top edge of a piece clears every ray's requirement: the overlap eta with the
  previous ring's bottom edge where the water continues (eq. overlap_constraint, in image
  angles), the pointing margin above the farthest point where it starts afresh;
* the pitch is the depression of the ring's centre (eq. pitch_sequence), capped at
  pitch_max; the band down to the image bottom edge says which rays the piece sweeps.

Radians and metres; pure functions of the mission and the profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auslun_core.camera import vfov_from_hfov
from auslun_core.mission import Mission
from auslun_core.planning.plan import ground_range_m, ground_ranges_m
from auslun_core.planning.polar import PolarProfile
from auslun_core.types import FloatArray


# ------------------------------------------------------------------------------ detection
def max_hfov_for_range_rad(mission: Mission, range_m: FloatArray | float) -> FloatArray:
    """Widest HFOV showing the nominal target at >= gamma_w of the width at ground range
    ``range_m`` (eq. detection_constraint, slant range as the depth bound), unquantised."""
    s = mission.search
    slant = np.hypot(np.asarray(range_m, dtype=float), mission.altitude_m)
    return 2.0 * np.arctan(s.target_length_m / (2.0 * s.min_width_fraction * slant))


def detection_limit_m(mission: Mission) -> float:
    """Farthest ground range where even the narrowest HFOV meets gamma_w."""
    s = mission.search
    hmin = mission.pod.zoom.steps_rad[0] if mission.pod.zoom.steps_rad else mission.pod.zoom.hfov_min_rad
    slant = s.target_length_m / (2.0 * s.min_width_fraction * math.tan(hmin / 2.0))
    h = mission.altitude_m
    return math.sqrt(slant * slant - h * h) * (1.0 - 1e-9) if slant > h else 0.0


def quantize_hfov(mission: Mission, hfov: FloatArray) -> FloatArray:
    """The widest settable HFOV not above each of ``hfov`` (NaN where no zoom step is narrow enough)."""
    zoom = mission.pod.zoom
    hfov = np.minimum(hfov, zoom.hfov_max_rad)
    if zoom.continuous:
        return hfov
    steps = np.asarray(zoom.steps_rad)
    idx = np.searchsorted(steps, hfov * (1 + 1e-12), side="right") - 1
    return np.where(idx >= 0, steps[np.maximum(idx, 0)], np.nan)


# ------------------------------------------------------------------------------ ray runs
def window_min(bearings: FloatArray, values: FloatArray, half_width: float) -> FloatArray:
    """Minimum of ``values`` over bearings within +-half_width of each sample."""
    lo = np.searchsorted(bearings, bearings - half_width, side="left")
    hi = np.searchsorted(bearings, bearings + half_width, side="right")
    out = values.copy()
    width = int((hi - lo).max()) if len(bearings) else 0
    idx = np.arange(len(bearings))
    for k in range(1, width + 1):
        for j in (idx - k, idx + k):
            ok = (j >= lo) & (j < hi) & (j >= 0) & (j < len(bearings))
            out[ok] = np.minimum(out[ok], values[j[ok]])
    return out


def index_runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Inclusive index runs where ``mask`` is true."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


# ------------------------------------------------------------------------------ state
@dataclass
class RayState:
    """Per-ray bookkeeping of the far-to-near construction."""

    far_m: FloatArray  # farthest polygon range still to cover (-inf: done / no water)
    bottom_prev: FloatArray  # depression of the previous ring's bottom edge (NaN: none)
    vfov_prev: FloatArray


@dataclass
class Piece:
    """A bearing run of rays flown with one pitch and one HFOV."""

    lo: int
    hi: int  # inclusive ray indices
    hfov: float
    vfov: float = 0.0
    top: float = 0.0  # depression of the image's top edge
    pitch: float = 0.0
    bottom: float = 0.0
    far_m: float = 0.0
    swept: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))


@dataclass
class RingContext:
    """The mission, the profile and the ray state while one ring is built."""

    mission: Mission
    profile: PolarProfile
    state: RayState
    step_rad: float
    req_cont: FloatArray = field(default_factory=lambda: np.zeros(0))
    req_fresh: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def h(self) -> float:
        return self.mission.altitude_m

    def span(self, p: Piece) -> float:
        b = self.profile.bearings_rad
        return float(b[p.hi] - b[p.lo]) + self.step_rad

    def begin_ring(self) -> None:
        """Per-ray requirements on the next ring's image top edge (depression, rad).

        A ray whose remaining water continues from the previous ring's bottom edge needs the
        overlap of eq. overlap_constraint: top <= bottom_prev - eta (V_prev + V) / 2, i.e.
        ``cont - eta V / 2``; a ray whose water starts afresh needs the top to clear its
        farthest point by the pointing margin: top <= ``fresh``.
        """
        s = self.mission.search
        st = self.state
        act = st.far_m > 0
        bprev = st.bottom_prev
        rho_prev = ground_ranges_m(self.h, np.nan_to_num(bprev, nan=-1.0))
        continuing = act & np.isfinite(bprev) & np.isclose(st.far_m, rho_prev, rtol=1e-9, atol=1e-9)
        self.req_cont = np.where(continuing, bprev - s.ring_overlap * st.vfov_prev / 2.0, np.inf)
        dep_far = np.arctan2(self.h, np.where(act, st.far_m, 1.0))
        self.req_fresh = np.where(act & ~continuing, dep_far - s.pointing_margin_rad, np.inf)

    def shape(self, pc: Piece) -> Piece:
        """Pitch and band of a piece: its image top clears every ray's requirement."""
        pc.vfov = vfov_from_hfov(pc.hfov, self.mission.pod.aspect_ratio)
        sl = slice(pc.lo, pc.hi + 1)
        top_cont = float(self.req_cont[sl].min()) - self.mission.search.ring_overlap * pc.vfov / 2.0
        pc.top = min(top_cont, float(self.req_fresh[sl].min()))
        return self.place(pc)

    def place(self, pc: Piece) -> Piece:
        """Pitch from the top edge (capped at pitch_max), bottom edge, and which rays the
        band reaches (eq. pitch_sequence: the pitch is the depression of the ring's centre)."""
        s = self.mission.search
        pc.pitch = min(pc.top + pc.vfov / 2.0, s.pitch_max_rad)
        pc.top = pc.pitch - pc.vfov / 2.0
        pc.bottom = pc.pitch + pc.vfov / 2.0
        rho_b = ground_range_m(self.h, pc.bottom)
        far = self.state.far_m[pc.lo : pc.hi + 1]
        pc.swept = (far > 0) & (far >= rho_b * (1 - 1e-12))
        pc.far_m = float(far.max()) if len(far) else 0.0
        return pc
