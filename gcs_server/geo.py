"""Geographic polygons (GeoJSON, KML) to the local ENU frame, given a geodetic origin
(pymap3d does WGS84 -> ENU).  Degrees in, metres out.

What is read (and :data:`GEOJSON_SCHEMA` states, for the OpenAPI document):

* GeoJSON: a ``Polygon`` geometry, a ``Feature`` with one, or a ``FeatureCollection`` whose
  first Polygon feature is taken (every Polygon feature of it must be well formed; features of
  other geometries are skipped).  The outer ring is the search polygon (holes are ignored);
  positions are ``[lon, lat]`` or ``[lon, lat, alt]`` numbers (the altitude is ignored: the
  water is at the origin's altitude).  A feature's ``properties.name`` names the mission when it
  is a valid mission name.  Other members are ignored.
* KML: the first ``<coordinates>`` element (``lon,lat[,alt]`` tuples), the first ``<name>``.

Every refusal is a :class:`~auslun_core.mission.MissionError` naming the field (``geojson...``,
``kml...``); the converted polygon then meets the mission file's rules (at most
:data:`~auslun_core.mission.MAX_POLYGON_VERTICES` entries, within
:data:`~auslun_core.mission.COORD_LIMIT_M` of the origin, simple).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import Any

import pymap3d

from auslun_core.mission import MAX_POLYGON_VERTICES, NAME_MAX_CHARS, NAME_PATTERN, MissionError

#: the name of a mission made from a polygon that brings none
DEFAULT_NAME = "imported polygon"

_LON = {"type": "number", "minimum": -180.0, "maximum": 180.0, "description": "longitude, deg"}
_LAT = {"type": "number", "minimum": -90.0, "maximum": 90.0, "description": "latitude, deg"}
_POSITION = {"type": "array", "minItems": 2, "maxItems": 3, "prefixItems": [_LON, _LAT], "items": {"type": "number"}}
_RING = {"type": "array", "minItems": 3, "maxItems": MAX_POLYGON_VERTICES, "items": _POSITION,
         "description": "the outer ring: [lon, lat(, alt)] positions (a closed ring repeats the first)"}
_POLYGON = {"type": "object", "required": ["type", "coordinates"],
            "properties": {"type": {"const": "Polygon"},
                           "coordinates": {"type": "array", "minItems": 1, "prefixItems": [_RING],
                                           "description": "the outer ring, then holes (ignored)"}}}
_POLYGON_FEATURE = {"type": "object", "required": ["type", "geometry"],
                    "properties": {"type": {"const": "Feature"}, "geometry": _POLYGON,
                                   "properties": {"type": ["object", "null"],
                                                  "description": "its 'name' names the mission when it is a "
                                                                 "valid mission name"}}}
_OTHER_FEATURE = {"type": "object", "description": "a feature of another geometry: skipped",
                  "properties": {"geometry": {"anyOf": [{"type": "null"},
                                                        {"type": "object",
                                                         "properties": {"type": {"not": {"const": "Polygon"}}}}]}}}
_COLLECTION = {"type": "object", "required": ["type", "features"],
               "properties": {"type": {"const": "FeatureCollection"},
                              "features": {"type": "array", "items": {"anyOf": [_POLYGON_FEATURE, _OTHER_FEATURE]},
                                           "contains": _POLYGON_FEATURE,
                                           "description": "the first Polygon feature is the search polygon"}}}
#: the GeoJSON this module reads (JSON Schema 2020-12)
GEOJSON_SCHEMA: dict[str, Any] = {
    "description": "A GeoJSON Polygon, a Feature with one, or a FeatureCollection with one (the first is "
                   "taken); WGS84 degrees. The ring, converted to the local frame, must meet the mission's "
                   "polygon rules (simple, within 50 km of the origin).",
    "oneOf": [_POLYGON, _POLYGON_FEATURE, _COLLECTION],
}


def _ring_of_polygon(obj: Any, where: str) -> list[Any]:
    if not isinstance(obj, dict) or obj.get("type") != "Polygon":
        raise MissionError(f"{where}.type", "expected a Polygon geometry")
    coords = obj.get("coordinates")
    if not isinstance(coords, list) or not coords or not isinstance(coords[0], list):
        raise MissionError(f"{where}.coordinates", "expected [[[lon, lat], ...], ...holes]")
    ring = coords[0]
    if not 3 <= len(ring) <= MAX_POLYGON_VERTICES:
        raise MissionError(f"{where}.coordinates[0]", f"needs 3 to {MAX_POLYGON_VERTICES} positions, got {len(ring)}")
    for i, v in enumerate(ring):
        ok = isinstance(v, list) and 2 <= len(v) <= 3 and all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in v)
        if not ok:
            raise MissionError(f"{where}.coordinates[0][{i}]", f"expected [lon, lat] or [lon, lat, alt] numbers, "
                                                               f"got {v!r}")
        if not (-180 <= v[0] <= 180 and -90 <= v[1] <= 90):
            raise MissionError(f"{where}.coordinates[0][{i}]", f"longitude/latitude out of range: {v!r}")
    return ring


def _polygon_feature(obj: Any, where: str) -> tuple[list[Any], str | None]:
    if not isinstance(obj, dict) or obj.get("type") != "Feature":
        raise MissionError(f"{where}.type", "expected a Feature")
    props = obj.get("properties")
    if props is not None and not isinstance(props, dict):
        raise MissionError(f"{where}.properties", "expected an object or null")
    ring = _ring_of_polygon(obj.get("geometry"), f"{where}.geometry")
    name = (props or {}).get("name")
    return ring, name if _valid_name(name) else None


def _valid_name(name: Any) -> bool:
    return isinstance(name, str) and len(name) <= NAME_MAX_CHARS and re.search(NAME_PATTERN, name) is not None


def _ring_from_geojson(obj: Any) -> tuple[list[Any], str | None]:
    if not isinstance(obj, dict):
        raise MissionError("geojson", "expected a JSON object")
    kind = obj.get("type")
    if kind == "Polygon":
        return _ring_of_polygon(obj, "geojson"), None
    if kind == "Feature":
        return _polygon_feature(obj, "geojson")
    if kind == "FeatureCollection":
        feats = obj.get("features")
        if not isinstance(feats, list):
            raise MissionError("geojson.features", "expected a list of features")
        found: tuple[list[Any], str | None] | None = None
        for i, f in enumerate(feats):
            where = f"geojson.features[{i}]"
            if not isinstance(f, dict):
                raise MissionError(where, "expected a feature object")
            geometry = f.get("geometry")
            if geometry is not None and not isinstance(geometry, dict):
                raise MissionError(f"{where}.geometry", "expected an object or null")
            if geometry is not None and geometry.get("type") == "Polygon":
                got = _polygon_feature(f, where)
                found = found or got
        if found is None:
            raise MissionError("geojson.features", "no Polygon feature")
        return found
    raise MissionError("geojson.type", f"expected Polygon, Feature or FeatureCollection, got {kind!r}")


def _ring_from_kml(text: str) -> tuple[list[list[float]], str | None]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise MissionError("kml", f"not valid XML: {exc}") from exc
    coords = None
    name = None
    for el in root.iter():
        tag = el.tag.split("}")[-1] if isinstance(el.tag, str) else ""
        if tag == "name" and name is None and el.text:
            name = el.text.strip()
        if tag == "coordinates" and coords is None and el.text:
            coords = el.text
    if coords is None:
        raise MissionError("kml", "no <coordinates> of a polygon found")
    ring = []
    for tok in coords.split():
        parts = tok.split(",")
        try:
            vals = [float(p) for p in parts[:3]]
        except ValueError as exc:
            raise MissionError("kml.coordinates", f"cannot read {tok!r}") from exc
        if len(vals) < 2 or not all(math.isfinite(v) for v in vals):
            raise MissionError("kml.coordinates", f"expected lon,lat[,alt], got {tok!r}")
        ring.append(vals)
    if len(ring) > MAX_POLYGON_VERTICES:
        raise MissionError("kml.coordinates", f"at most {MAX_POLYGON_VERTICES} positions, got {len(ring)}")
    return ring, name if _valid_name(name) else None


def polygon_to_local(ring: list[Any], lat0: float, lon0: float, alt0: float) -> list[list[float]]:
    """[lon, lat(, alt)] vertices to local [x east, y north] metres (a closing vertex dropped)."""
    out = []
    for i, v in enumerate(ring):
        if not isinstance(v, list | tuple) or len(v) < 2:
            raise MissionError(f"polygon[{i}]", f"expected [lon, lat], got {v!r}")
        try:
            lon, lat = float(v[0]), float(v[1])
        except (TypeError, ValueError) as exc:
            raise MissionError(f"polygon[{i}]", f"expected numbers, got {v!r}") from exc
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise MissionError(f"polygon[{i}]", f"latitude/longitude out of range: {v!r}")
        e, n, _ = pymap3d.geodetic2enu(lat, lon, alt0, lat0, lon0, alt0)
        out.append([float(e), float(n)])
    if len(out) >= 2 and out[0] == out[-1]:
        out.pop()
    return out


def mission_from_geo(geojson: Any | None, kml: str | None, origin: tuple[float, float, float] | None,
                     name: str | None) -> dict[str, Any]:
    """A mission-file object (default parameters) from a geographic polygon."""
    if geojson is not None:
        ring, found = _ring_from_geojson(geojson)
    elif kml is not None:
        ring, found = _ring_from_kml(kml)
    else:
        raise MissionError("mission", "give a mission object, a GeoJSON polygon or a KML polygon")
    if origin is None:
        raise MissionError("origin", "a geographic polygon needs the geodetic origin of the local frame "
                                     "(origin_lat, origin_lon, origin_alt)")
    return {"name": name or found or DEFAULT_NAME, "polygon": polygon_to_local(ring, *origin)}
