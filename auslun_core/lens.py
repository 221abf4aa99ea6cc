"""Zoom-lens records: the HFOV of a zoom lens at each multiplier, and the MAVLink RANGE percent
that maps onto it (:class:`LensModel`), with the shipped records of the common pods
(``lenses.json``, each figure cited to its source) and an operator's own (:func:`lens_from_dict`).

A pinhole zoom: z = tan(HFOV_wide / 2) / tan(HFOV / 2); ZOOM_TYPE_RANGE as ArduPilot maps it onto
a SIYI pod, linearly in the multiplier: percent = 100 (z - 1) / (z_max - 1).  A measured
zoom-to-HFOV table, where given, replaces the pinhole model (monotone interpolation in
ln z, ln tan(H / 2), exact for a pinhole lens).  Radians inside; degrees only in the records.
Pure: no I/O beyond reading the records file.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from auslun_core.frames import degrees_exact

LENSES_FILE = "lenses.json"
_LENS_KEYS = frozenset({"name", "hfov_wide_deg", "zoom_max", "zoom_step", "table", "model", "source", "notes"})
#: a record's name holds a character other than ASCII white space (a regular expression searched
#: for; the mission's JSON Schema states the same)
NON_BLANK_PATTERN = r"[^ \t\n\r\f\v]"
#: a record's HFOVs (``hfov_wide_deg``, the table's), degrees: at least this, below 180
HFOV_MIN_DEG = 0.05
#: the largest ``zoom_max``
ZOOM_MAX_LIMIT = 1000.0
#: longest ``table``
MAX_TABLE_ROWS = 1000


# --------------------------------------------------------------------------------------------- lens


@dataclass(frozen=True)
class LensModel:
    """A zoom lens: HFOV as a function of the zoom multiplier, and ArduPilot's RANGE percent.

    Attributes:
        name: the record's name.
        hfov_wide_rad: HFOV at 1x, in (0, pi).
        zoom_max: the multiplier RANGE 100 % maps onto (>= 1).
        table: optional measured ``(zoom, hfov_rad)`` pairs, zoom strictly increasing from 1 to
            ``zoom_max``, HFOV strictly decreasing from ``hfov_wide_rad``; replaces the pinhole
            model (interpolated in log zoom / log tan(HFOV/2)).
        zoom_step: the multiplier resolution of the camera's absolute zoom (0: continuous).
    """

    name: str
    hfov_wide_rad: float
    zoom_max: float
    table: tuple[tuple[float, float], ...] | None = None
    zoom_step: float = 0.0
    _log_table: tuple[tuple[float, ...], tuple[float, ...]] | None = field(
        default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not re.search(NON_BLANK_PATTERN, self.name):
            raise ValueError(f"lens.name: must be a non-empty string, got {self.name!r}")
        w = "lens"
        if not (finite_number(self.hfov_wide_rad) and 0.0 < self.hfov_wide_rad < math.pi):
            raise ValueError(f"{w}.hfov_wide_rad: must be in (0, pi), got {self.hfov_wide_rad!r}")
        if not (finite_number(self.zoom_max) and self.zoom_max >= 1.0):
            raise ValueError(f"{w}.zoom_max: must be a finite number >= 1, got {self.zoom_max!r}")
        step = self.zoom_step
        if not (finite_number(step) and (step == 0.0 or 0.0 < step < self.zoom_max - 1.0)):
            raise ValueError(f"{w}.zoom_step: must be 0 or in (0, zoom_max - 1), got {self.zoom_step!r}")
        if self.table is None:
            return
        tab = tuple((float(z), float(h)) for z, h in self.table)
        if len(tab) < 2:
            raise ValueError(f"{w}.table: needs at least 2 (zoom, hfov) pairs, got {len(tab)}")
        for i, (z, h) in enumerate(tab):
            if not (finite_number(z) and finite_number(h) and z >= 1.0 and 0.0 < h < math.pi):
                raise ValueError(f"{w}.table[{i}]: zoom must be >= 1 and hfov in (0, pi), got ({z!r}, {h!r})")
            if i and not (z > tab[i - 1][0] and h < tab[i - 1][1]):
                raise ValueError(f"{w}.table[{i}]: zoom must increase and hfov decrease along the table, "
                                 f"got ({z!r}, {h!r}) after {tab[i - 1]!r}")
        if abs(tab[0][0] - 1.0) > 1e-9:
            raise ValueError(f"{w}.table[0]: must start at zoom 1, got {tab[0][0]!r}")
        if abs(tab[-1][0] - self.zoom_max) > 1e-9 * self.zoom_max:
            raise ValueError(f"{w}.table[{len(tab) - 1}]: must end at zoom_max {self.zoom_max!r}, got {tab[-1][0]!r}")
        if abs(tab[0][1] - self.hfov_wide_rad) > math.radians(1e-6):
            raise ValueError(f"{w}.table[0]: hfov must equal hfov_wide ({math.degrees(self.hfov_wide_rad)!r} deg), "
                             f"got {math.degrees(tab[0][1])!r} deg")
        object.__setattr__(self, "table", tab)
        logs = (tuple(math.log(z) for z, _ in tab), tuple(math.log(math.tan(h / 2.0)) for _, h in tab))
        object.__setattr__(self, "_log_table", logs)

    # --- zoom <-> HFOV

    def hfov_for_zoom(self, zoom: float) -> float:
        """HFOV (rad) at multiplier ``zoom`` (clamped to [1, zoom_max])."""
        z = min(max(zoom, 1.0), self.zoom_max)
        if self._log_table is None:
            return 2.0 * math.atan(math.tan(self.hfov_wide_rad / 2.0) / z)
        return 2.0 * math.atan(math.exp(_interp(math.log(z), *self._log_table)))

    def zoom_for_hfov(self, hfov_rad: float) -> float:
        """Multiplier giving ``hfov_rad`` (clamped to [1, zoom_max])."""
        if not (finite_number(hfov_rad) and 0.0 < hfov_rad < math.pi):
            raise ValueError(f"hfov_rad: must be in (0, pi), got {hfov_rad!r}")
        lt = math.log(math.tan(hfov_rad / 2.0))
        if self._log_table is None:
            z = math.tan(self.hfov_wide_rad / 2.0) / math.tan(hfov_rad / 2.0)
        else:
            log_z, log_t = self._log_table
            z = math.exp(_interp(-lt, tuple(-v for v in log_t), log_z))  # -log tan increases along the table
        return min(max(z, 1.0), self.zoom_max)

    # --- RANGE percent

    def percent_for_zoom(self, zoom: float) -> float:
        """ArduPilot's RANGE percent for multiplier ``zoom``: 100 (z - 1) / (z_max - 1), in [0, 100]."""
        if self.zoom_max <= 1.0:
            return 0.0
        return min(max(100.0 * (zoom - 1.0) / (self.zoom_max - 1.0), 0.0), 100.0)

    def zoom_for_percent(self, percent: float) -> float:
        """Multiplier of RANGE ``percent`` (clamped to [0, 100]): 1 + (z_max - 1) percent / 100."""
        return 1.0 + (self.zoom_max - 1.0) * min(max(percent, 0.0), 100.0) / 100.0

    def percent_for_hfov(self, hfov_rad: float) -> float:
        """RANGE percent giving ``hfov_rad`` (clamped to the lens's range)."""
        return self.percent_for_zoom(self.zoom_for_hfov(hfov_rad))

    def hfov_for_percent(self, percent: float) -> float:
        """HFOV (rad) at RANGE ``percent``."""
        return self.hfov_for_zoom(self.zoom_for_percent(percent))

    @property
    def hfov_narrow_rad(self) -> float:
        """HFOV (rad) at ``zoom_max``."""
        return self.hfov_for_zoom(self.zoom_max)

    def clamp_hfov(self, hfov_rad: float) -> float:
        """``hfov_rad`` clamped to [narrow, wide]."""
        return min(max(hfov_rad, self.hfov_narrow_rad), self.hfov_wide_rad)


def finite_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """Piecewise-linear interpolation on increasing ``xs``, linear extrapolation beyond the ends."""
    if x <= xs[0]:
        i = 0
    elif x >= xs[-1]:
        i = len(xs) - 2
    else:
        i = next(k for k in range(len(xs) - 1) if xs[k] <= x <= xs[k + 1])
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


def pchip_interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    """Monotone piecewise-cubic (Fritsch-Carlson) interpolation on strictly increasing ``xs``."""
    n = len(xs)
    if n == 2 or x <= xs[0] or x >= xs[-1]:
        return _interp(x, xs, ys)
    h = [xs[i + 1] - xs[i] for i in range(n - 1)]
    d = [(ys[i + 1] - ys[i]) / h[i] for i in range(n - 1)]
    m = [d[0]] + [0.0] * (n - 2) + [d[-1]]
    for i in range(1, n - 1):
        if d[i - 1] * d[i] > 0.0:
            w1, w2 = 2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]
            m[i] = (w1 + w2) / (w1 / d[i - 1] + w2 / d[i])
    for i in (0, n - 1):  # keep the end slopes monotone
        k = 0 if i == 0 else n - 2
        if m[i] * d[k] <= 0.0:
            m[i] = 0.0
        elif abs(m[i]) > 3.0 * abs(d[k]):
            m[i] = 3.0 * d[k]
    i = next(k for k in range(n - 1) if xs[k] <= x <= xs[k + 1])
    t = (x - xs[i]) / h[i]
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * ys[i] + h10 * h[i] * m[i] + h01 * ys[i + 1] + h11 * h[i] * m[i + 1]


def pinhole_lens(name: str, hfov_wide_rad: float, hfov_narrow_rad: float, zoom_step: float = 0.0) -> LensModel:
    """A pinhole zoom lens from its widest and narrowest HFOV: zoom_max = tan(wide / 2) / tan(narrow / 2)
    (the mission's pod section gives both; 30x for the paper's 63.49-2.36 deg pod)."""
    if not (finite_number(hfov_narrow_rad) and 0.0 < hfov_narrow_rad <= hfov_wide_rad):
        raise ValueError(f"lens.hfov_narrow: must be in (0, hfov_wide], got {hfov_narrow_rad!r}")
    return LensModel(name, hfov_wide_rad, math.tan(hfov_wide_rad / 2) / math.tan(hfov_narrow_rad / 2),
                     zoom_step=zoom_step)


def lens_from_dict(d: Mapping[str, Any], where: str = "lens") -> LensModel:
    """A :class:`LensModel` from a record in degrees (``lenses.json``, or the mission's pod section).

    Keys: ``name`` (str), ``hfov_wide_deg`` (in (0, 180)), ``zoom_max`` (>= 1), optional
    ``zoom_step`` (>= 0, multiplier resolution), optional ``table`` (list of ``[zoom, hfov_deg]``
    from zoom 1 to ``zoom_max``), and the free-text ``model``, ``source``, ``notes``.  Errors are
    ValueError naming the field: ``"<where>.hfov_wide_deg: must be in (0, 180), got 200"``.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{where}: must be an object, got {type(d).__name__}")
    unknown = sorted(set(d) - _LENS_KEYS)
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key (known: {', '.join(sorted(_LENS_KEYS))})")
    for key in ("name", "hfov_wide_deg", "zoom_max"):
        if key not in d:
            raise ValueError(f"{where}.{key}: required")
    name = d["name"]
    if not isinstance(name, str) or not re.search(NON_BLANK_PATTERN, name):
        raise ValueError(f"{where}.name: must be a non-empty string, got {name!r}")
    hw = d["hfov_wide_deg"]
    if not (finite_number(hw) and HFOV_MIN_DEG <= hw < 180.0):
        raise ValueError(f"{where}.hfov_wide_deg: must be in [{HFOV_MIN_DEG:g}, 180), got {hw!r}")
    zm = d["zoom_max"]
    if not (finite_number(zm) and 1.0 <= zm <= ZOOM_MAX_LIMIT):
        raise ValueError(f"{where}.zoom_max: must be in [1, {ZOOM_MAX_LIMIT:g}], got {zm!r}")
    step = d.get("zoom_step", 0.0)
    if not (finite_number(step) and step >= 0.0 and (step == 0.0 or step < zm - 1.0)):
        raise ValueError(f"{where}.zoom_step: must be 0 or in (0, zoom_max - 1), got {step!r}")
    table: tuple[tuple[float, float], ...] | None = None
    if d.get("table") is not None:
        raw = d["table"]
        if not isinstance(raw, list) or not 2 <= len(raw) <= MAX_TABLE_ROWS:
            raise ValueError(f"{where}.table: must be a list of 2 to {MAX_TABLE_ROWS} [zoom, hfov_deg] pairs, "
                             f"got {raw!r}")
        pairs: list[tuple[float, float]] = []
        for i, pair in enumerate(raw):
            if not (isinstance(pair, list | tuple) and len(pair) == 2 and all(finite_number(v) for v in pair)):
                raise ValueError(f"{where}.table[{i}]: must be a [zoom, hfov_deg] pair of numbers, got {pair!r}")
            z, h = float(pair[0]), float(pair[1])
            if not (1.0 <= z <= ZOOM_MAX_LIMIT and HFOV_MIN_DEG <= h < 180.0):
                raise ValueError(f"{where}.table[{i}]: zoom must be in [1, {ZOOM_MAX_LIMIT:g}] and hfov_deg in "
                                 f"[{HFOV_MIN_DEG:g}, 180), got {pair!r}")
            if pairs and not (z > pairs[-1][0] and h < pairs[-1][1]):
                raise ValueError(f"{where}.table[{i}]: zoom must increase and hfov_deg decrease along the table, "
                                 f"got {pair!r} after {list(pairs[-1])!r}")
            pairs.append((z, h))
        if abs(pairs[0][0] - 1.0) > 1e-9:
            raise ValueError(f"{where}.table[0]: must start at zoom 1, got {raw[0]!r}")
        if abs(pairs[0][1] - hw) > 1e-6:
            raise ValueError(f"{where}.table[0]: hfov_deg must equal hfov_wide_deg ({hw!r}), got {pairs[0][1]!r}")
        if abs(pairs[-1][0] - zm) > 1e-9 * zm:
            raise ValueError(f"{where}.table[{len(pairs) - 1}]: must end at zoom_max ({zm!r}), got {raw[-1]!r}")
        table = tuple((z, math.radians(h)) for z, h in pairs)
    for key in ("model", "notes"):
        if key in d and not isinstance(d[key], str):
            raise ValueError(f"{where}.{key}: must be a string, got {d[key]!r}")
    if "source" in d and not isinstance(d["source"], str | dict):
        raise ValueError(f"{where}.source: must be a string or an object, got {d['source']!r}")
    return LensModel(name=name, hfov_wide_rad=math.radians(hw), zoom_max=float(zm), table=table,
                     zoom_step=float(step))


def lens_to_dict(lens: LensModel) -> dict[str, Any]:
    """The record of ``lens`` in degrees, as :func:`lens_from_dict` reads it (round-trips)."""
    out: dict[str, Any] = {"name": lens.name, "hfov_wide_deg": degrees_exact(lens.hfov_wide_rad),
                           "zoom_max": lens.zoom_max}
    if lens.zoom_step:
        out["zoom_step"] = lens.zoom_step
    if lens.table is not None:
        out["table"] = [[z, degrees_exact(h)] for z, h in lens.table]
    return out


def load_lenses(path: str | Path | None = None) -> dict[str, LensModel]:
    """The lens records of ``lenses.json`` (next to this module unless ``path``), by name."""
    if path is None:
        text = resources.files("auslun_core").joinpath(LENSES_FILE).read_text("utf-8")
        where = LENSES_FILE
    else:
        text = Path(path).read_text("utf-8")
        where = str(path)
    doc = json.loads(text)
    records = doc.get("lenses") if isinstance(doc, dict) else None
    if not isinstance(records, list):
        raise ValueError(f"{where}.lenses: must be a list of lens records")
    out: dict[str, LensModel] = {}
    for i, rec in enumerate(records):
        lens = lens_from_dict(rec, where=f"{where}.lenses[{i}]")
        if lens.name in out:
            raise ValueError(f"{where}.lenses[{i}].name: duplicate name {lens.name!r}")
        out[lens.name] = lens
    return out


def named_lens(name: str) -> LensModel:
    """The lens a server's ``--lens`` names: ``pod``, the paper's pod (a pinhole zoom between its
    HFOV limits), or a shipped record's name.

    Raises:
        KeyError: no shipped record of that name.
    """
    if name == "pod":
        from auslun_core import params

        return pinhole_lens("pod", params.HFOV_MAX_RAD, params.HFOV_MIN_RAD)
    return load_lenses()[name]


# --------------------------------------------------------------------------------------- controller


__all__ = ["LENSES_FILE", "LensModel", "lens_from_dict", "lens_to_dict", "load_lenses", "named_lens", "pinhole_lens"]
