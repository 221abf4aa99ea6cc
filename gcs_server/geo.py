"""Geographic polygons (GeoJSON, KML) to the local ENU frame, given a geodetic origin
(pymap3d does WGS84 -> ENU).  Degrees in, metres out."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import pymap3d

from auslun_core.mission import MissionError


def _ring_from_geojson(obj: dict[str, Any]) -> tuple[list[list[float]], str | None]:
    kind = obj.get("type")
    if kind == "FeatureCollection":
        feats = obj.get("features") or []
        for f in feats:
            if isinstance(f, dict) and (f.get("geometry") or {}).get("type") == "Polygon":
                return _ring_from_geojson(f)
        raise MissionError("geojson.features", "no Polygon feature")
    if kind == "Feature":
        name = (obj.get("properties") or {}).get("name")
        ring, _ = _ring_from_geojson(obj.get("geometry") or {})
        return ring, name if isinstance(name, str) else None
    if kind == "Polygon":
        coords = obj.get("coordinates")
        if not isinstance(coords, list) or not coords or not isinstance(coords[0], list):
            raise MissionError("geojson.coordinates", "expected [[[lon, lat], ...]]")
        return coords[0], None
    raise MissionError("geojson.type", f"expected Polygon, Feature or FeatureCollection, got {kind!r}")


def _ring_from_kml(text: str) -> tuple[list[list[float]], str | None]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise MissionError("kml", f"not valid XML: {exc}") from exc
    coords = None
    name = None
    for el in root.iter():
        tag = el.tag.split("}")[-1]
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
            ring.append([float(p) for p in parts[:3]])
        except ValueError as exc:
            raise MissionError("kml.coordinates", f"cannot read {tok!r}") from exc
    return ring, name


def polygon_to_local(ring: list[Any], lat0: float, lon0: float, alt0: float) -> list[list[float]]:
    """[lon, lat(, alt)] vertices to local [x east, y north] metres."""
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


def mission_from_geo(geojson: dict[str, Any] | None, kml: str | None, origin: tuple[float, float, float] | None,
                     name: str | None) -> dict[str, Any]:
    """A mission-file object (default parameters) from a geographic polygon."""
    if origin is None:
        raise MissionError("origin", "a geographic polygon needs the geodetic origin of the local frame")
    if geojson is not None:
        ring, found = _ring_from_geojson(geojson)
    elif kml is not None:
        ring, found = _ring_from_kml(kml)
    else:
        raise MissionError("mission", "give a mission object, a GeoJSON polygon or a KML polygon")
    return {"name": name or found or "imported polygon", "polygon": polygon_to_local(ring, *origin)}
