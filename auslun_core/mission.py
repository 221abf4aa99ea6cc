"""Mission description: search polygon, fixed hover point, search and pod parameters.

Defaults are the paper's parameter table (tab:simulation_parameters, held by
:mod:`auslun_core.params`).  Files and the API speak degrees (``*_deg``); the dataclasses hold
radians.  Every validation error names the field (in the file's own dotted form, e.g.
``search.ring_overlap``) and the reason.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Polygon

from auslun_core import params
from auslun_core.camera import ZoomModel
from auslun_core.lens import LensModel, lens_from_dict, lens_to_dict, load_lenses

#: Mission files shipped with the package (the three planning cases of the paper's table).
CASE_NAMES = ("yas", "corridor", "bay")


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
        _check(0.0 <= self.pointing_margin_rad < math.radians(10), "search.pointing_margin_deg",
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
        """Build from the mission-file form (degrees); raises :class:`MissionError`."""
        if not isinstance(data, Mapping):
            raise MissionError("mission", "expected a JSON object")
        polygon = _polygon(data.get("polygon"))
        uav = _uav(data.get("uav", {}))
        s = _section(data, "search")
        p = _section(data, "pod")
        search = SearchParams(
            yaw_center_rad=math.radians(_num(s, "search", "yaw_center_deg", 0.0)),
            yaw_span_rad=math.radians(_num(s, "search", "yaw_span_deg", params.YAW_SPAN_DEG)),
            target_length_m=_num(s, "search", "target_length_m", params.TARGET_LENGTH_M),
            min_width_fraction=_num(s, "search", "min_width_fraction", params.MIN_WIDTH_FRACTION),
            ring_overlap=_num(s, "search", "ring_overlap", params.RING_OVERLAP),
            in_view_time_s=_num(s, "search", "in_view_time_s", params.IN_VIEW_TIME_S),
            pointing_margin_rad=math.radians(_num(s, "search", "pointing_margin_deg", 0.25)),
            pitch_max_rad=math.radians(_num(s, "search", "pitch_max_deg", 90.0)),
        )
        lens = _lens(p)
        pod = PodParams(
            zoom=_zoom(p, lens),
            lens=lens,
            aspect_ratio=_aspect(p.get("aspect_ratio", params.ASPECT_RATIO)),
            max_rate_rad_s=math.radians(_num(p, "pod", "max_rate_deg_s", 20.0)),
            zoom_full_range_s=_num(p, "pod", "zoom_full_range_s", 4.0),
        )
        v = _section(data, "vessels")
        vessels = VesselParams(
            usv_max_speed_m_s=_num(v, "vessels", "usv_max_speed_m_s", params.USV_MAX_SPEED_M_S),
            target_max_speed_m_s=_num(v, "vessels", "target_max_speed_m_s", params.TARGET_MAX_SPEED_M_S),
            usv_cruise_speed_m_s=_num(v, "vessels", "usv_cruise_speed_m_s", params.USV_CRUISE_SPEED_M_S),
        )
        known = {"name", "polygon", "uav", "search", "pod", "vessels"}
        name = data.get("name", "mission")
        if not isinstance(name, str) or not name.strip():
            raise MissionError("name", "must be a non-empty string")
        extra = {k: v for k, v in data.items() if k not in known}
        return cls(name=name, polygon_xy_m=polygon, uav_position_m=uav, search=search, pod=pod, vessels=vessels,
                   extra=extra)

    def to_dict(self) -> dict[str, Any]:
        """The mission-file form (degrees); ``from_dict(to_dict())`` round-trips."""
        s, p = self.search, self.pod
        pod: dict[str, Any] = {
            "hfov_min_deg": math.degrees(p.zoom.hfov_min_rad),
            "hfov_max_deg": math.degrees(p.zoom.hfov_max_rad),
            "aspect_ratio": p.aspect_ratio,
            "max_rate_deg_s": math.degrees(p.max_rate_rad_s),
            "zoom_full_range_s": p.zoom_full_range_s,
        }
        if p.zoom.steps_rad:
            pod["zoom_steps_deg"] = [math.degrees(v) for v in p.zoom.steps_rad]
        if p.lens is not None:
            pod["lens"] = lens_to_dict(p.lens)
        out: dict[str, Any] = {
            "name": self.name,
            "polygon": [list(v) for v in self.polygon_xy_m],
            "uav": dict(zip("xyz", self.uav_position_m, strict=True)),
            "search": {
                "yaw_center_deg": math.degrees(s.yaw_center_rad),
                "yaw_span_deg": math.degrees(s.yaw_span_rad),
                "target_length_m": s.target_length_m,
                "min_width_fraction": s.min_width_fraction,
                "ring_overlap": s.ring_overlap,
                "in_view_time_s": s.in_view_time_s,
                "pointing_margin_deg": math.degrees(s.pointing_margin_rad),
                "pitch_max_deg": math.degrees(s.pitch_max_rad),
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


def _num(sec: Mapping[str, Any], where: str, key: str, default: float) -> float:
    v = sec.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MissionError(f"{where}.{key}", f"expected a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise MissionError(f"{where}.{key}", f"must be finite, got {v}")
    return v


def _polygon(raw: Any) -> tuple[tuple[float, float], ...]:
    if raw is None:
        raise MissionError("polygon", "missing (a list of [x, y] vertices in metres)")
    if not isinstance(raw, list):
        raise MissionError("polygon", "expected a list of [x, y] vertices in metres")
    pts: list[tuple[float, float]] = []
    for i, v in enumerate(raw):
        if (
            not isinstance(v, list | tuple)
            or len(v) != 2
            or any(isinstance(c, bool) or not isinstance(c, int | float) for c in v)
        ):
            raise MissionError(f"polygon[{i}]", f"expected [x, y] numbers, got {v!r}")
        x, y = float(v[0]), float(v[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise MissionError(f"polygon[{i}]", f"vertex must be finite, got {[x, y]}")
        pts.append((x, y))
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts.pop()  # a closed ring is accepted
    return tuple(pts)


def _uav(raw: Any) -> tuple[float, float, float]:
    if isinstance(raw, Mapping):
        x0, y0, z0 = params.UAV_POSITION_M
        return (_num(raw, "uav", "x", x0), _num(raw, "uav", "y", y0), _num(raw, "uav", "z", z0))
    raise MissionError("uav", f"expected an object {{x, y, z}} in metres, got {raw!r}")


def _aspect(raw: Any) -> float:
    if isinstance(raw, str):
        try:
            if ":" in raw:
                a, b = raw.split(":", 1)
                value = float(a) / float(b)
            else:
                value = float(raw)
        except (ValueError, ZeroDivisionError) as exc:
            raise MissionError("pod.aspect_ratio", f"cannot read {raw!r} (use 1.778 or '16:9')") from exc
    elif isinstance(raw, int | float) and not isinstance(raw, bool):
        value = float(raw)
    else:
        raise MissionError("pod.aspect_ratio", f"expected a number or 'W:H', got {raw!r}")
    if not (math.isfinite(value) and value > 0):
        raise MissionError("pod.aspect_ratio", f"must be a finite number > 0, got {raw!r}")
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
    lo_default = math.degrees(lens.hfov_narrow_rad) if lens is not None else params.HFOV_MIN_DEG
    hi_default = math.degrees(lens.hfov_wide_rad) if lens is not None else params.HFOV_MAX_DEG
    lo = _num(p, "pod", "hfov_min_deg", lo_default)
    hi = _num(p, "pod", "hfov_max_deg", hi_default)
    if not 0 < lo < 180:
        raise MissionError("pod.hfov_min_deg", f"must be in (0, 180), got {lo:g}")
    if not 0 < hi < 180:
        raise MissionError("pod.hfov_max_deg", f"must be in (0, 180), got {hi:g}")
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
        vals = []
        for i, v in enumerate(steps):
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= float(v) <= hi:
                raise MissionError(f"pod.zoom_steps_deg[{i}]", f"must be a number within [{lo:g}, {hi:g}], got {v!r}")
            vals.append(math.radians(float(v)))
        return ZoomModel(lo_r, hi_r, tuple(sorted(set(vals))))
    if count is not None:
        if isinstance(count, bool) or not isinstance(count, int) or count < 2:
            raise MissionError("pod.zoom_step_count", f"must be an integer >= 2, got {count!r}")
        return ZoomModel.geometric(lo_r, hi_r, count)
    return ZoomModel(lo_r, hi_r)
