"""Mission description: search polygon, fixed hover point, search and pod parameters.

Defaults are the paper's parameter table (tab:simulation_parameters, held by
:mod:`auslun_core.params`).  Files and the API speak degrees (``*_deg``); the dataclasses hold
radians.  Every validation error names the field (in the file's own dotted form, e.g.
``search.ring_overlap``) and the reason.

The rules of the file form are stated once, here: each number's interval in the file's own
unit (:data:`FIELD_LIMITS`, checked on the value as written, before any conversion), the
coordinate bound, the vertex and name limits, the aspect-ratio pattern.  The mission file's
JSON Schema (:mod:`auslun_core.mission_schema`, the API's OpenAPI document) is built from the
same constants; the rules a JSON Schema cannot state (a simple polygon, one field bounded by
another) are :data:`CROSS_FIELD_RULES`.  Decision: the bounds are engineering limits wide
enough for any pod on a hovering UAV (they keep the planner's arithmetic finite and its time
bounded: a 1000-vertex polygon plans in about 5 s, an aspect ratio of 1e-4 took 30 s).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Polygon

from auslun_core import params
from auslun_core.camera import ZoomModel
from auslun_core.frames import degrees_exact
from auslun_core.lens import NON_BLANK_PATTERN, LensModel, lens_from_dict, lens_to_dict, load_lenses

#: Mission files shipped with the package (the three planning cases of the paper's table).
CASE_NAMES = ("yas", "corridor", "bay")

#: bound on |x| and |y| of the polygon's vertices and of the hover point (m, local frame): far
#: beyond the detection range of a camera on a hovering UAV (the tangent plane is within 0.2 km
#: of the sea's surface there)
COORD_LIMIT_M = 50_000.0
#: most entries of ``polygon`` (a closed ring's repeated first vertex counts)
MAX_POLYGON_VERTICES = 1000
#: longest ``name``, characters
NAME_MAX_CHARS = 200
#: a ``name`` holds a character other than ASCII white space (a regular expression searched for)
NAME_PATTERN = NON_BLANK_PATTERN
#: the string forms of ``pod.aspect_ratio``: ``"W:H"`` or a decimal (digits and one point each)
ASPECT_PATTERN = r"^[0-9]+(\.[0-9]+)?(:[0-9]+(\.[0-9]+)?)?$"
#: longest ``pod.zoom_steps_deg`` list, and the largest ``pod.zoom_step_count``
MAX_ZOOM_STEPS = 1000


@dataclass(frozen=True)
class Interval:
    """The admissible interval of a mission-file number, in the file's unit (degrees, metres,
    seconds), closed unless ``lo_open`` / ``hi_open``."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    def holds(self, v: float) -> bool:
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    def __str__(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"


_COORD = Interval(-COORD_LIMIT_M, COORD_LIMIT_M)
_HFOV = Interval(0.05, 180.0, hi_open=True)
_SPEED = Interval(0.0, 100.0, lo_open=True)

#: every number of the mission file with its interval (file units), by dotted field name;
#: ``pod.zoom_steps_deg[]`` is each entry of that list
FIELD_LIMITS: dict[str, Interval] = {
    "polygon[][]": _COORD,
    "uav.x": _COORD,
    "uav.y": _COORD,
    "uav.z": Interval(0.1, 10_000.0),
    "search.yaw_center_deg": Interval(-360.0, 360.0),
    "search.yaw_span_deg": Interval(0.01, 360.0),
    "search.target_length_m": Interval(0.1, 1000.0),
    "search.min_width_fraction": Interval(0.001, 1.0),
    "search.ring_overlap": Interval(0.0, 1.0, hi_open=True),
    "search.in_view_time_s": Interval(0.01, 3600.0),
    "search.pointing_margin_deg": Interval(0.0, 10.0, hi_open=True),
    "search.pitch_max_deg": Interval(0.01, 90.0),
    "pod.hfov_min_deg": _HFOV,
    "pod.hfov_max_deg": _HFOV,
    "pod.zoom_steps_deg[]": _HFOV,
    "pod.zoom_step_count": Interval(2, MAX_ZOOM_STEPS),
    "pod.aspect_ratio": Interval(0.25, 4.0),
    "pod.max_rate_deg_s": Interval(0.1, 1000.0),
    "pod.zoom_full_range_s": Interval(0.01, 600.0),
    "vessels.usv_max_speed_m_s": _SPEED,
    "vessels.target_max_speed_m_s": _SPEED,
    "vessels.usv_cruise_speed_m_s": _SPEED,
}

#: the rules of the file form that relate one value to another, which a JSON Schema cannot
#: state (the mission's schema lists them in its description; a refusal names the field)
CROSS_FIELD_RULES: tuple[str, ...] = (
    "polygon: a simple polygon (no self-intersection) of non-zero area, with at least 3 distinct vertices "
    "once a repeated closing vertex is dropped",
    "pod.hfov_min_deg <= pod.hfov_max_deg; with pod.lens both within the lens's range (their defaults), "
    "which must reach no narrower than 0.05 deg",
    "pod.zoom_steps_deg: each within [hfov_min_deg, hfov_max_deg]; pod.zoom_step_count needs "
    "hfov_min_deg < hfov_max_deg, far enough apart for that many distinct steps",
    "pod.aspect_ratio as a string: its value (W / H) in [0.25, 4]",
    "pod.lens record: zoom_step 0 or below zoom_max - 1; table from zoom 1 at hfov_wide_deg to zoom_max, "
    "zoom increasing and hfov_deg decreasing",
    "vessels.usv_cruise_speed_m_s <= vessels.usv_max_speed_m_s",
)


class MissionError(ValueError):
    """Invalid mission input.

    Attributes:
        field: dotted path of the offending field (``polygon``, ``search.ring_overlap``...).
        reason: what is wrong with it.
    """

    def __init__(self, field_name: str, reason: str) -> None:
        super().__init__(f"{field_name}: {reason}")
        self.field = field_name
        self.reason = reason


@dataclass(frozen=True)
class SearchParams:
    """Search-design parameters (radians, metres, seconds).

    Attributes:
        yaw_center_rad: centre of the admissible pod yaw sector, counter-clockwise from +x.
        yaw_span_rad: width of the admissible sector, (0, 2 pi].
        target_length_m: nominal target length L_tar.
        min_width_fraction: gamma_w, the least fraction of the image width the target must span.
        ring_overlap: eta, vertical overlap of adjacent rings as a fraction of their mean VFOV.
        in_view_time_s: T_s, time a point stays in one HFOV during a sweep.
        pointing_margin_rad: pod pointing error allowed for: sweep ends are extended by it,
            and the outermost/innermost image edges clear the polygon by it.
        pitch_max_rad: steepest admissible pod pitch (down positive); pi/2 is nadir.
    """

    yaw_center_rad: float = 0.0
    yaw_span_rad: float = params.YAW_SPAN_RAD
    target_length_m: float = params.TARGET_LENGTH_M
    min_width_fraction: float = params.MIN_WIDTH_FRACTION
    ring_overlap: float = params.RING_OVERLAP
    in_view_time_s: float = params.IN_VIEW_TIME_S
    pointing_margin_rad: float = math.radians(0.25)
    pitch_max_rad: float = math.pi / 2

    def __post_init__(self) -> None:
        _check(0.0 < self.yaw_span_rad <= 2 * math.pi + 1e-12, "search.yaw_span_deg",
               f"must be in (0, 360], got {math.degrees(self.yaw_span_rad):g}")
        _check(self.target_length_m > 0, "search.target_length_m", f"must be > 0, got {self.target_length_m:g}")
        _check(0.0 < self.min_width_fraction <= 1.0, "search.min_width_fraction",
               f"must be in (0, 1], got {self.min_width_fraction:g}")
        _check(0.0 <= self.ring_overlap < 1.0, "search.ring_overlap", f"must be in [0, 1), got {self.ring_overlap:g}")
        _check(self.in_view_time_s > 0, "search.in_view_time_s", f"must be > 0, got {self.in_view_time_s:g}")
        _check(0.0 <= self.pointing_margin_rad < math.radians(10) + 1e-12, "search.pointing_margin_deg",
               f"must be in [0, 10), got {math.degrees(self.pointing_margin_rad):g}")
        _check(0.0 < self.pitch_max_rad <= math.pi / 2 + 1e-12, "search.pitch_max_deg",
               f"must be in (0, 90], got {math.degrees(self.pitch_max_rad):g}")


@dataclass(frozen=True)
class PodParams:
    """Pod limits.

    Attributes:
        zoom: HFOV limits and optional discrete zoom steps.
        aspect_ratio: image width / height.
        max_rate_rad_s: slew rate used for repositioning between sweeps.
        zoom_full_range_s: time the zoom takes from the widest to the narrowest HFOV; zoom
            changes are modelled at a constant rate in log(HFOV).
        lens: the camera's zoom lens, where the mission names one (``pod.lens``: a shipped
            record's name or a record of its own); a GCS whose camera refuses HFOV zoom commands
            it by RANGE through this lens.  None: a pinhole zoom between the HFOV limits.
    """

    zoom: ZoomModel = field(default_factory=ZoomModel)
    aspect_ratio: float = params.ASPECT_RATIO
    max_rate_rad_s: float = math.radians(20.0)
    zoom_full_range_s: float = 4.0
    lens: LensModel | None = None

    def __post_init__(self) -> None:
        _check(self.aspect_ratio > 0, "pod.aspect_ratio", f"must be > 0, got {self.aspect_ratio:g}")
        _check(self.max_rate_rad_s > 0, "pod.max_rate_deg_s", f"must be > 0, got {math.degrees(self.max_rate_rad_s):g}")
        _check(self.zoom_full_range_s > 0, "pod.zoom_full_range_s", f"must be > 0, got {self.zoom_full_range_s:g}")

    @property
    def zoom_log_rate_per_s(self) -> float:
        """Zoom speed as d ln(HFOV)/dt (1/s)."""
        ratio = self.zoom.hfov_max_rad / self.zoom.hfov_min_rad
        return max(math.log(ratio), 1e-6) / self.zoom_full_range_s


@dataclass(frozen=True)
class VesselParams:
    """What the estimator may assume of the two vessels (mission file section ``vessels``).

    Attributes:
        usv_max_speed_m_s: the USV's top horizontal speed (m/s).
        target_max_speed_m_s: the target's largest drift or speed while it is localised (m/s).
        usv_cruise_speed_m_s: the USV's speed when guided, which the intercept point assumes
            (m/s, at most the top speed).
    """

    usv_max_speed_m_s: float = params.USV_MAX_SPEED_M_S
    target_max_speed_m_s: float = params.TARGET_MAX_SPEED_M_S
    usv_cruise_speed_m_s: float = params.USV_CRUISE_SPEED_M_S

    def __post_init__(self) -> None:
        for name in ("usv_max_speed_m_s", "target_max_speed_m_s", "usv_cruise_speed_m_s"):
            v = getattr(self, name)
            _check(math.isfinite(v) and v > 0, f"vessels.{name}", f"must be > 0, got {v:g}")
        _check(self.usv_cruise_speed_m_s <= self.usv_max_speed_m_s, "vessels.usv_cruise_speed_m_s",
               f"must be <= usv_max_speed_m_s ({self.usv_max_speed_m_s:g}), got {self.usv_cruise_speed_m_s:g}")


@dataclass(frozen=True)
class Mission:
    """A planning mission in the local ENU frame (metres).

    Attributes:
        name: label.
        polygon_xy_m: search polygon vertices (x east, y north), not closed.
        uav_position_m: fixed hover point (x, y, z), z = altitude above the water.
        search: search-design parameters.
        pod: pod limits.
        vessels: the vessel classes' speed bounds (the estimator's velocity prior and bound).
        extra: keys of the file this module does not interpret (kept on save).
    """

    name: str
    polygon_xy_m: tuple[tuple[float, float], ...]
    uav_position_m: tuple[float, float, float] = params.UAV_POSITION_M
    search: SearchParams = field(default_factory=SearchParams)
    pod: PodParams = field(default_factory=PodParams)
    vessels: VesselParams = field(default_factory=VesselParams)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = self.polygon_xy_m
        _check(len(pts) >= 3, "polygon", f"needs at least 3 vertices, got {len(pts)}")
        for i, p in enumerate(pts):
            _check(len(p) == 2 and all(math.isfinite(c) for c in p), f"polygon[{i}]",
                   f"vertex must be two finite numbers, got {list(p)}")
        poly = Polygon(pts)
        if not poly.is_valid:
            raise MissionError("polygon", f"not a simple polygon ({shapely.is_valid_reason(poly)})")
        _check(poly.area > 0, "polygon", "has zero area")
        for name, v in zip("xyz", self.uav_position_m, strict=True):
            _check(math.isfinite(v), f"uav.{name}", f"must be finite, got {v}")
        _check(self.uav_position_m[2] > 0, "uav.z", f"altitude must be > 0, got {self.uav_position_m[2]:g}")

    @property
    def polygon(self) -> Polygon:
        return Polygon(self.polygon_xy_m)

    @property
    def altitude_m(self) -> float:
        return self.uav_position_m[2]

    @property
    def uav_xy_m(self) -> tuple[float, float]:
        return self.uav_position_m[0], self.uav_position_m[1]

    # ----------------------------------------------------------------------- file form
    @classmethod
    def from_dict(cls, data: Any) -> Mission:
        """Build from the mission-file form (degrees); raises :class:`MissionError`.

        Every number is checked against :data:`FIELD_LIMITS` as written, then converted; keys
        this module does not know are kept at the top level (:attr:`extra`) and ignored inside
        the sections."""
        if not isinstance(data, Mapping):
            raise MissionError("mission", "expected a JSON object")
        polygon = _polygon(data.get("polygon"))
        uav = _uav(data.get("uav", {}))
        s = _section(data, "search")
        p = _section(data, "pod")
        search = SearchParams(
            yaw_center_rad=math.radians(_ranged(s, "search", "yaw_center_deg", 0.0)),
            yaw_span_rad=math.radians(_ranged(s, "search", "yaw_span_deg", params.YAW_SPAN_DEG)),
            target_length_m=_ranged(s, "search", "target_length_m", params.TARGET_LENGTH_M),
            min_width_fraction=_ranged(s, "search", "min_width_fraction", params.MIN_WIDTH_FRACTION),
            ring_overlap=_ranged(s, "search", "ring_overlap", params.RING_OVERLAP),
            in_view_time_s=_ranged(s, "search", "in_view_time_s", params.IN_VIEW_TIME_S),
            pointing_margin_rad=math.radians(_ranged(s, "search", "pointing_margin_deg", 0.25)),
            pitch_max_rad=math.radians(_ranged(s, "search", "pitch_max_deg", 90.0)),
        )
        lens = _lens(p)
        pod = PodParams(
            zoom=_zoom(p, lens),
            lens=lens,
            aspect_ratio=_aspect(p.get("aspect_ratio", params.ASPECT_RATIO)),
            max_rate_rad_s=math.radians(_ranged(p, "pod", "max_rate_deg_s", 20.0)),
            zoom_full_range_s=_ranged(p, "pod", "zoom_full_range_s", 4.0),
        )
        v = _section(data, "vessels")
        vessels = VesselParams(
            usv_max_speed_m_s=_ranged(v, "vessels", "usv_max_speed_m_s", params.USV_MAX_SPEED_M_S),
            target_max_speed_m_s=_ranged(v, "vessels", "target_max_speed_m_s", params.TARGET_MAX_SPEED_M_S),
            usv_cruise_speed_m_s=_ranged(v, "vessels", "usv_cruise_speed_m_s", params.USV_CRUISE_SPEED_M_S),
        )
        known = {"name", "polygon", "uav", "search", "pod", "vessels"}
        name = _name(data.get("name", "mission"))
        extra = {k: v for k, v in data.items() if k not in known}
        return cls(name=name, polygon_xy_m=polygon, uav_position_m=uav, search=search, pod=pod, vessels=vessels,
                   extra=extra)

    def to_dict(self) -> dict[str, Any]:
        """The mission-file form (degrees); ``from_dict(to_dict())`` gives an equal mission
        (the degrees are chosen to convert back to the very same radians)."""
        s, p = self.search, self.pod
        deg = degrees_exact
        pod: dict[str, Any] = {
            "hfov_min_deg": deg(p.zoom.hfov_min_rad),
            "hfov_max_deg": deg(p.zoom.hfov_max_rad),
            "aspect_ratio": p.aspect_ratio,
            "max_rate_deg_s": deg(p.max_rate_rad_s),
            "zoom_full_range_s": p.zoom_full_range_s,
        }
        if p.zoom.steps_rad:
            n = len(p.zoom.steps_rad)
            geometric = n >= 2 and p.zoom.hfov_min_rad < p.zoom.hfov_max_rad and \
                ZoomModel.geometric(p.zoom.hfov_min_rad, p.zoom.hfov_max_rad, n).steps_rad == p.zoom.steps_rad
            if geometric:  # the count reads back as the very same steps (their degrees might not)
                pod["zoom_step_count"] = n
            else:
                pod["zoom_steps_deg"] = [deg(v) for v in p.zoom.steps_rad]
        if p.lens is not None:
            pod["lens"] = lens_to_dict(p.lens)
        out: dict[str, Any] = {
            "name": self.name,
            "polygon": [list(v) for v in self.polygon_xy_m],
            "uav": dict(zip("xyz", self.uav_position_m, strict=True)),
            "search": {
                "yaw_center_deg": deg(s.yaw_center_rad),
                "yaw_span_deg": deg(s.yaw_span_rad),
                "target_length_m": s.target_length_m,
                "min_width_fraction": s.min_width_fraction,
                "ring_overlap": s.ring_overlap,
                "in_view_time_s": s.in_view_time_s,
                "pointing_margin_deg": deg(s.pointing_margin_rad),
                "pitch_max_deg": deg(s.pitch_max_rad),
            },
            "pod": pod,
            "vessels": {"usv_max_speed_m_s": self.vessels.usv_max_speed_m_s,
                        "target_max_speed_m_s": self.vessels.target_max_speed_m_s,
                        "usv_cruise_speed_m_s": self.vessels.usv_cruise_speed_m_s},
        }
        out.update(self.extra)
        return out


def load_mission(source: str | Path) -> Mission:
    """Load a mission file, or one of the shipped cases by name (``yas``, ``corridor``, ``bay``).

    Raises:
        MissionError: unreadable file, bad JSON or invalid content (field ``file`` for I/O).
    """
    if isinstance(source, str) and source in CASE_NAMES:
        text = resources.files("auslun_core").joinpath("cases", f"{source}.json").read_text()
        return Mission.from_dict(json.loads(text))
    return Mission.from_dict(read_json_file(source, MissionError, "shipped cases"))


def read_json_file(source: str | Path, error: type[MissionError], what: str) -> Any:
    """The JSON content of a file, or ``error`` with field ``file`` naming what went wrong
    (with a hint at the names of ``what`` when the path looks like a name)."""
    path = Path(source)
    try:
        text = path.read_text()
    except OSError as exc:
        hint = f" (or one of the {what}: {', '.join(CASE_NAMES)})" if not path.suffix else ""
        raise error("file", f"cannot read {str(path)!r}: {exc.strerror or exc}{hint}") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error("file", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from exc


# --------------------------------------------------------------------------- helpers
def _check(ok: bool, field_name: str, reason: str) -> None:
    if not ok:
        raise MissionError(field_name, reason)


def _section(data: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    sec = data.get(name, {})
    if not isinstance(sec, Mapping):
        raise MissionError(name, "expected an object")
    return sec


def json_integer(v: Any) -> int | None:
    """``v`` as a JSON integer (``3`` and ``3.0`` alike, as JSON Schema's ``integer`` reads them),
    else None (booleans, fractions, non-numbers)."""
    if isinstance(v, bool):
        return None
    if isinstance(v, int):
        return v
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return int(v)
    return None


def _number(v: Any, field_name: str) -> float:
    """A JSON number (not a boolean) as a finite float; MissionError naming ``field_name``."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MissionError(field_name, f"expected a number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:
        raise MissionError(field_name, f"must be finite, got {v}") from None
    if not math.isfinite(x):
        raise MissionError(field_name, f"must be finite, got {x}")
    return x


def _num(sec: Mapping[str, Any], where: str, key: str, default: float) -> float:
    return _number(sec.get(key, default), f"{where}.{key}")


def _ranged(sec: Mapping[str, Any], where: str, key: str, default: float) -> float:
    """The number ``sec[key]`` (or ``default``), within its :data:`FIELD_LIMITS` interval as written."""
    name = f"{where}.{key}"
    v = _number(sec.get(key, default), name)
    lim = FIELD_LIMITS[name]
    if not lim.holds(v):
        raise MissionError(name, f"must be in {lim}, got {v:g}")
    return v


def _name(raw: Any) -> str:
    if not isinstance(raw, str) or not re.search(NAME_PATTERN, raw):
        raise MissionError("name", "must be a non-empty string (not only white space)")
    if len(raw) > NAME_MAX_CHARS:
        raise MissionError("name", f"at most {NAME_MAX_CHARS} characters, got {len(raw)}")
    return raw


def _polygon(raw: Any) -> tuple[tuple[float, float], ...]:
    if raw is None:
        raise MissionError("polygon", "missing (a list of [x, y] vertices in metres)")
    if not isinstance(raw, list):
        raise MissionError("polygon", "expected a list of [x, y] vertices in metres")
    if len(raw) < 3:
        raise MissionError("polygon", f"needs at least 3 vertices, got {len(raw)}")
    if len(raw) > MAX_POLYGON_VERTICES:
        raise MissionError("polygon", f"at most {MAX_POLYGON_VERTICES} vertices, got {len(raw)}")
    lim = FIELD_LIMITS["polygon[][]"]
    pts: list[tuple[float, float]] = []
    for i, v in enumerate(raw):
        if (
            not isinstance(v, list | tuple)
            or len(v) != 2
            or any(isinstance(c, bool) or not isinstance(c, int | float) for c in v)
        ):
            raise MissionError(f"polygon[{i}]", f"expected [x, y] numbers, got {v!r}")
        x, y = (_number(c, f"polygon[{i}]") for c in v)
        if not (lim.holds(x) and lim.holds(y)):
            raise MissionError(f"polygon[{i}]", f"x and y must be in {lim} m, got {[x, y]}")
        pts.append((x, y))
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts.pop()  # a closed ring is accepted
    return tuple(pts)


def _uav(raw: Any) -> tuple[float, float, float]:
    if isinstance(raw, Mapping):
        x0, y0, z0 = params.UAV_POSITION_M
        return (_ranged(raw, "uav", "x", x0), _ranged(raw, "uav", "y", y0), _ranged(raw, "uav", "z", z0))
    raise MissionError("uav", f"expected an object {{x, y, z}} in metres, got {raw!r}")


def _aspect(raw: Any) -> float:
    lim = FIELD_LIMITS["pod.aspect_ratio"]
    if isinstance(raw, str):
        if not re.match(ASPECT_PATTERN, raw):
            raise MissionError("pod.aspect_ratio", f"cannot read {raw!r} (use 1.778 or '16:9')")
        a, _, b = raw.partition(":")
        value = float(a) / float(b or 1) if float(b or 1) else math.inf
    elif isinstance(raw, int | float) and not isinstance(raw, bool):
        value = _number(raw, "pod.aspect_ratio")
    else:
        raise MissionError("pod.aspect_ratio", f"expected a number or 'W:H', got {raw!r}")
    if not (math.isfinite(value) and lim.holds(value)):
        raise MissionError("pod.aspect_ratio", f"must be in {lim}, got {raw!r}")
    return value


def _lens(p: Mapping[str, Any]) -> LensModel | None:
    """``pod.lens``: a shipped record's name (``lenses.json``) or a record of its own (degrees)."""
    raw = p.get("lens")
    if raw is None:
        return None
    if isinstance(raw, str):
        shipped = load_lenses()
        if raw not in shipped:
            raise MissionError("pod.lens", f"unknown lens {raw!r} (shipped: {', '.join(sorted(shipped))}; or give a "
                                           "record with name, hfov_wide_deg, zoom_max)")
        return shipped[raw]
    try:
        return lens_from_dict(raw, "pod.lens")
    except ValueError as exc:
        where, _, reason = str(exc).partition(": ")
        raise MissionError(where, reason or str(exc)) from None


def _zoom(p: Mapping[str, Any], lens: LensModel | None = None) -> ZoomModel:
    """The HFOV limits (defaults: the lens's range where a lens is given, else the paper's pod)."""
    lo_default = degrees_exact(lens.hfov_narrow_rad) if lens is not None else params.HFOV_MIN_DEG
    hi_default = degrees_exact(lens.hfov_wide_rad) if lens is not None else params.HFOV_MAX_DEG
    if lens is not None and not FIELD_LIMITS["pod.hfov_min_deg"].holds(lo_default):
        raise MissionError("pod.lens", f"its narrowest HFOV, {lo_default:g} deg, is outside the mission's "
                                       f"{FIELD_LIMITS['pod.hfov_min_deg']} deg")
    lo = _ranged(p, "pod", "hfov_min_deg", lo_default)
    hi = _ranged(p, "pod", "hfov_max_deg", hi_default)
    if lo > hi:
        raise MissionError("pod.hfov_min_deg", f"must not exceed hfov_max_deg ({hi:g}), got {lo:g}")
    if lens is not None and (lo < lo_default - 1e-6 or hi > hi_default + 1e-6):
        field_name = "pod.hfov_min_deg" if lo < lo_default - 1e-6 else "pod.hfov_max_deg"
        raise MissionError(field_name, f"must lie within the lens {lens.name!r}'s range {lo_default:.3f}-"
                                       f"{hi_default:.3f} deg, got {lo:g}-{hi:g}")
    lo_r, hi_r = math.radians(lo), math.radians(hi)
    steps = p.get("zoom_steps_deg")
    count = p.get("zoom_step_count")
    if steps is not None and count is not None:
        raise MissionError("pod.zoom_steps_deg", "give zoom_steps_deg or zoom_step_count, not both")
    if steps is not None:
        if not isinstance(steps, list) or not steps:
            raise MissionError("pod.zoom_steps_deg", "expected a non-empty list of HFOVs in degrees")
        if len(steps) > MAX_ZOOM_STEPS:
            raise MissionError("pod.zoom_steps_deg", f"at most {MAX_ZOOM_STEPS} steps, got {len(steps)}")
        vals = []
        for i, v in enumerate(steps):
            x = _number(v, f"pod.zoom_steps_deg[{i}]")
            if not (FIELD_LIMITS["pod.zoom_steps_deg[]"].holds(x) and lo <= x <= hi):
                raise MissionError(f"pod.zoom_steps_deg[{i}]", f"must be a number within [{lo:g}, {hi:g}], got {v!r}")
            vals.append(math.radians(x))
        return ZoomModel(lo_r, hi_r, tuple(sorted(set(vals))))
    if count is not None:
        n = json_integer(count)
        if n is None or not FIELD_LIMITS["pod.zoom_step_count"].holds(n):
            raise MissionError("pod.zoom_step_count",
                               f"must be an integer in {FIELD_LIMITS['pod.zoom_step_count']}, got {count!r}")
        count = n
        if not lo < hi:
            raise MissionError("pod.zoom_step_count", f"needs hfov_min_deg < hfov_max_deg, got {lo:g} and {hi:g}")
        try:
            return ZoomModel.geometric(lo_r, hi_r, int(count))
        except ValueError:  # the steps coincide in floating point
            raise MissionError("pod.zoom_step_count", f"{int(count)} steps between {lo:g} and {hi:g} deg are not "
                                                      "distinct: fewer steps or limits further apart") from None
    return ZoomModel(lo_r, hi_r)
