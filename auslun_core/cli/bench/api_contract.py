"""The rules of the API's bodies that a JSON Schema cannot state, as a fuzzer must know them.

The OpenAPI document (:mod:`gcs_server.openapi`) states every field's type, interval, pattern
and enumeration; what it cannot state is listed in the mission schema's description
(:data:`auslun_core.mission.CROSS_FIELD_RULES`): a simple polygon, one value bounded by
another, a GeoJSON polygon near the origin the query names, a KML document, an image file.  A
request that breaks one of them is refused with 422 naming the field, as it must be; so a
generator of *valid* requests (schemathesis's positive cases) has to know them, or it reports
the refusal as "schema-valid request rejected".  This module is that knowledge:

* :func:`cross_field_problems` lists the rules a schema-valid mission document breaks;
  ``tests/unit/test_mission_schema.py`` holds it to the validation (a schema-valid document is
  accepted exactly when it breaks none);
* :func:`repair_mission`, :func:`repair_scenario`, :func:`geojson_near`, :func:`kml_near` and
  :func:`template_png` turn a generated body into one that meets them, changing as little as
  they can (the fuzzer's hooks, :mod:`auslun_core.cli.bench.api_hooks`, apply them to the
  positive cases only; negative cases stay as generated).

Degrees and metres, as in the files.  No printing, no I/O.
"""

from __future__ import annotations

import copy
import hashlib
import math
from typing import Any

import numpy as np
import pymap3d
from shapely.geometry import MultiPoint, Polygon

from auslun_core import params
from auslun_core.camera import ZoomModel
from auslun_core.lens import LensModel, lens_from_dict, load_lenses
from auslun_core.mission import FIELD_LIMITS

#: the lens a repair puts in place of one whose narrow end is out of the mission's bounds
FALLBACK_LENS = "siyi_zr10"
#: radius of the polygons made around a geographic origin, m
GEO_RADIUS_M = 1500.0


# ------------------------------------------------------------------------------------ mission
def _vertices(raw: list[Any]) -> list[tuple[float, float]]:
    pts = [(float(v[0]), float(v[1])) for v in raw]
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts.pop()
    return pts


def polygon_ok(raw: list[Any]) -> bool:
    """The polygon rule: at least 3 vertices once a closing one is dropped, simple, non-zero area."""
    pts = _vertices(raw)
    if len(pts) < 3:
        return False
    poly = Polygon(pts)
    return bool(poly.is_valid and poly.area > 0)


def _lens_of(pod: dict[str, Any]) -> tuple[LensModel | None, str | None]:
    """(the lens, or None; the rule it breaks, or None)."""
    raw = pod.get("lens")
    if raw is None:
        return None, None
    if isinstance(raw, str):
        return load_lenses()[raw], None
    try:
        return lens_from_dict(raw, "pod.lens"), None
    except ValueError as exc:
        return None, f"pod.lens record: {exc}"


def _hfov_defaults(lens: LensModel | None) -> tuple[float, float]:
    if lens is None:
        return params.HFOV_MIN_DEG, params.HFOV_MAX_DEG
    return math.degrees(lens.hfov_narrow_rad), math.degrees(lens.hfov_wide_rad)


def _aspect_value(text: str) -> float:
    a, _, b = text.partition(":")
    den = float(b or 1)
    return float(a) / den if den else math.inf


def cross_field_problems(doc: dict[str, Any]) -> list[str]:
    """The cross-field rules a schema-valid mission document breaks (empty: none)."""
    out: list[str] = []
    if not polygon_ok(doc["polygon"]):
        out.append("polygon")
    pod = doc.get("pod", {})
    lens, lens_problem = _lens_of(pod)
    if lens_problem:
        out.append(lens_problem)
    lo_d, hi_d = _hfov_defaults(lens)
    if lens is not None and not FIELD_LIMITS["pod.hfov_min_deg"].holds(lo_d):
        out.append("pod.lens narrow end")
    lo, hi = pod.get("hfov_min_deg", lo_d), pod.get("hfov_max_deg", hi_d)
    if lo > hi:
        out.append("pod.hfov_min_deg > hfov_max_deg")
    if lens is not None and (lo < lo_d - 1e-6 or hi > hi_d + 1e-6):
        out.append("pod.hfov limits outside the lens")
    steps = pod.get("zoom_steps_deg")
    if steps and not all(lo <= s <= hi for s in steps):
        out.append("pod.zoom_steps_deg outside the limits")
    count = pod.get("zoom_step_count")
    if count is not None and lo <= hi:
        try:
            ZoomModel.geometric(math.radians(lo), math.radians(hi), int(count))
        except ValueError:
            out.append("pod.zoom_step_count: steps not distinct")
    aspect = pod.get("aspect_ratio")
    if isinstance(aspect, str) and not FIELD_LIMITS["pod.aspect_ratio"].holds(_aspect_value(aspect)):
        out.append("pod.aspect_ratio value")
    v = doc.get("vessels", {})
    cruise = v.get("usv_cruise_speed_m_s", params.USV_CRUISE_SPEED_M_S)
    if cruise > v.get("usv_max_speed_m_s", params.USV_MAX_SPEED_M_S):
        out.append("vessels.usv_cruise_speed_m_s > usv_max_speed_m_s")
    return out


def _repaired_polygon(raw: list[Any]) -> list[list[float]]:
    """The polygon itself when it is fine, else the convex hull of its vertices, else a
    100 m right triangle at its first vertex (inside the coordinate bounds)."""
    if polygon_ok(raw):
        return [list(map(float, v)) for v in raw]
    pts = _vertices(raw) or [(0.0, 0.0)]
    hull = MultiPoint(pts).convex_hull
    if isinstance(hull, Polygon) and hull.area > 0:
        ring = [list(map(float, c)) for c in hull.exterior.coords[:-1]]
        if polygon_ok(ring):
            return ring
    x, y = pts[0]
    dx = 100.0 if x <= 0 else -100.0
    dy = 100.0 if y <= 0 else -100.0
    return [[x, y], [x + dx, y], [x, y + dy]]


def repair_mission(doc: dict[str, Any]) -> dict[str, Any]:
    """A copy of a schema-valid mission document that also meets the cross-field rules (each
    broken one mended: the convex hull for a bad polygon, limits swapped or clamped, steps
    clamped, a count or a lens table dropped, a string ratio replaced, the cruise speed
    lowered to the top speed)."""
    out = copy.deepcopy(doc)
    out["polygon"] = _repaired_polygon(out["polygon"])
    pod = out.get("pod")
    if isinstance(pod, dict):
        _repair_pod(pod)
    v = out.get("vessels")
    if isinstance(v, dict):
        top = v.get("usv_max_speed_m_s", params.USV_MAX_SPEED_M_S)
        cruise = v.get("usv_cruise_speed_m_s", params.USV_CRUISE_SPEED_M_S)
        if cruise > top:
            if "usv_max_speed_m_s" in v:
                v["usv_cruise_speed_m_s"] = top
            else:
                v["usv_max_speed_m_s"] = cruise
    return out


def _repair_pod(pod: dict[str, Any]) -> None:
    lens_raw = pod.get("lens")
    if isinstance(lens_raw, dict):
        zm = float(lens_raw["zoom_max"])
        step = lens_raw.get("zoom_step", 0.0)
        if step and not step < zm - 1.0:
            lens_raw["zoom_step"] = 0.0
        if lens_raw.get("table") is not None and _lens_of(pod)[1]:
            lens_raw["table"] = None
    lens, problem = _lens_of(pod)
    lo_d, hi_d = _hfov_defaults(lens)
    if problem or (lens is not None and not FIELD_LIMITS["pod.hfov_min_deg"].holds(lo_d)):
        pod["lens"] = FALLBACK_LENS
        lens = load_lenses()[FALLBACK_LENS]
        lo_d, hi_d = _hfov_defaults(lens)
    if lens is not None:
        for key in ("hfov_min_deg", "hfov_max_deg"):
            if key in pod:
                pod[key] = min(max(pod[key], lo_d), hi_d)
    lo, hi = pod.get("hfov_min_deg", lo_d), pod.get("hfov_max_deg", hi_d)
    if lo > hi:
        if "hfov_min_deg" in pod and "hfov_max_deg" in pod:
            pod["hfov_min_deg"], pod["hfov_max_deg"] = hi, lo
        elif "hfov_min_deg" in pod:
            pod["hfov_min_deg"] = hi
        else:
            pod["hfov_max_deg"] = lo
        lo, hi = pod.get("hfov_min_deg", lo_d), pod.get("hfov_max_deg", hi_d)
    if pod.get("zoom_steps_deg"):
        pod["zoom_steps_deg"] = [min(max(s, lo), hi) for s in pod["zoom_steps_deg"]]
    count = pod.get("zoom_step_count")
    if count is not None:
        try:
            ZoomModel.geometric(math.radians(lo), math.radians(hi), int(count))
        except ValueError:
            del pod["zoom_step_count"]
    aspect = pod.get("aspect_ratio")
    if isinstance(aspect, str) and not FIELD_LIMITS["pod.aspect_ratio"].holds(_aspect_value(aspect)):
        pod["aspect_ratio"] = "16:9"


# ----------------------------------------------------------------------------------- scenario
def repair_scenario(sc: Any) -> Any:
    """A copy of a schema-valid scenario world with its drift range in order (lo <= hi)."""
    out = copy.deepcopy(sc)
    target = out.get("target") if isinstance(out, dict) else None
    if isinstance(target, dict) and isinstance(target.get("drift_m_s"), list):
        target["drift_m_s"] = sorted(target["drift_m_s"])
    return out


# -------------------------------------------------------------------------------- geographic
def _seed(obj: Any) -> int:
    return int.from_bytes(hashlib.sha256(repr(obj).encode()).digest()[:8], "big")


def ring_near(lat0: float, lon0: float, n: int, seed: int) -> list[list[float]]:
    """A simple ring of ``n`` vertices (3..1000) within :data:`GEO_RADIUS_M` of the origin, as
    [lon, lat] (a star-shaped polygon: increasing bearings, radii between 0.5 and 1 times the
    radius), not closed."""
    rng = np.random.default_rng(seed)
    n = min(max(n, 3), 1000)
    sector = 2.0 * math.pi / n
    bearings = sector * (np.arange(n) + 0.9 * rng.uniform(0.0, 1.0, n))  # one per sector: increasing
    radii = GEO_RADIUS_M * rng.uniform(0.5, 1.0, n)
    out = []
    for b, r in zip(bearings, radii, strict=True):
        lat, lon, _ = pymap3d.enu2geodetic(r * math.cos(b), r * math.sin(b), 0.0, lat0, lon0, 0.0)
        out.append([(float(lon) + 180.0) % 360.0 - 180.0, float(lat)])
    return out


def safe_origin(query: dict[str, Any]) -> dict[str, Any]:
    """``query`` with an origin a geographic body can be converted at (given, or added: 24.45 N,
    54.6 E; kept off the poles, where a ring's longitudes degenerate)."""
    q = dict(query)
    lat = q.get("origin_lat")
    lat = 24.45 if lat is None else float(lat)
    q["origin_lat"] = max(min(lat, 80.0), -80.0)
    if q.get("origin_lon") is None:
        q["origin_lon"] = 54.6
    return q


def geojson_near(gj: dict[str, Any], lat0: float, lon0: float) -> dict[str, Any]:
    """A copy of a schema-valid GeoJSON body whose Polygon rings are simple rings near the
    origin (as many positions as generated)."""
    out = copy.deepcopy(gj)

    def fix(polygon: dict[str, Any]) -> None:
        ring = polygon["coordinates"][0]
        polygon["coordinates"][0] = ring_near(lat0, lon0, len(ring), _seed(ring))

    if out["type"] == "Polygon":
        fix(out)
    elif out["type"] == "Feature":
        fix(out["geometry"])
    else:
        for f in out["features"]:
            g = f.get("geometry")
            if isinstance(g, dict) and g.get("type") == "Polygon":
                fix(g)
    return out


def kml_near(lat0: float, lon0: float, seed: Any) -> str:
    """A KML document of one placemark with a simple polygon near the origin."""
    ring = ring_near(lat0, lon0, 4 + _seed(seed) % 8, _seed(seed))
    coords = " ".join(f"{lon!r},{lat!r},0" for lon, lat in [*ring, ring[0]])
    return ("<?xml version='1.0' encoding='UTF-8'?><kml xmlns='http://www.opengis.net/kml/2.2'><Placemark>"
            "<name>fuzzed</name><Polygon><outerBoundaryIs><LinearRing><coordinates>" + coords +
            "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>")


# ------------------------------------------------------------------------------------- image
def template_png(seed: Any) -> bytes:
    """A PNG a template upload takes (16-2048 px a side, not flat): noise of a size drawn from
    ``seed``."""
    import cv2

    rng = np.random.default_rng(_seed(seed))
    h, w = (int(v) for v in rng.integers(16, 64, 2))
    ok, png = cv2.imencode(".png", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    assert ok
    return bytes(png.tobytes())


__all__ = ["cross_field_problems", "geojson_near", "kml_near", "polygon_ok",
           "repair_mission", "repair_scenario", "ring_near", "safe_origin", "template_png"]
