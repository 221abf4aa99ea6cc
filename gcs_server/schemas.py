"""Wire schemas of the HTTP API (degrees and metres at this edge), split by direction."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class Origin(BaseModel):
    """Geodetic origin of the local ENU frame (WGS84, degrees and metres)."""

    model_config = ConfigDict(extra="forbid")
    lat: float = Field(ge=-90, le=90)
    lon: float = Field(ge=-180, le=180)
    alt: float = 0.0


class MissionCreate(BaseModel):
    """A mission: the mission-file object, or a GeoJSON / KML polygon with a geodetic origin."""

    model_config = ConfigDict(extra="forbid")
    mission: dict[str, Any] | None = None
    geojson: dict[str, Any] | None = None
    kml: str | None = None
    origin: Origin | None = None
    name: str | None = Field(default=None, min_length=1, max_length=200)


class MissionPublic(BaseModel):
    id: str
    name: str
    created_at: float
    updated_at: float
    mission: dict[str, Any]


class MissionSummary(BaseModel):
    id: str
    name: str
    created_at: float
    updated_at: float


class RunCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mission_id: str = Field(min_length=1, max_length=64)
    seed: int = Field(default=1, ge=0, le=2**31 - 1)
    scenario: dict[str, Any] | None = None


class RecoveryTest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    duration_s: float = Field(gt=0, le=300)


class RunPublic(BaseModel):
    id: str
    mission_id: str
    status: str
    outcome: str | None = None
    mode: str | None = None
    started_at: float
    ended_at: float | None = None
    seed: int | None = None
    modes: list[dict[str, Any]] = []
    summary: dict[str, Any] | None = None
    snapshot: dict[str, Any] | None = None


class Health(BaseModel):
    status: str
    version: str
    link: str = "sim"
    vehicle: dict[str, Any] | None = None


class ModeInfo(BaseModel):
    """One supervisor mode as the console shows it."""

    name: str = Field(description="the mode's name, as events, runs and the state stream carry it")
    colour: str = Field(description="CSS hex colour of the mode badge, timeline and legend")
    terminal: bool = Field(description="a run ends in this mode (DONE, ABORTED)")


class UavDefaults(BaseModel):
    """Default hover point of a new mission (local ENU frame, metres)."""

    x: float
    y: float
    z: float = Field(description="hover altitude above the water, m")


class SearchDefaults(BaseModel):
    """Defaults of the mission file's ``search`` section (degrees, metres, seconds)."""

    yaw_center_deg: float
    yaw_span_deg: float
    target_length_m: float
    min_width_fraction: float
    ring_overlap: float
    in_view_time_s: float
    pointing_margin_deg: float
    pitch_max_deg: float


class PodDefaults(BaseModel):
    """Defaults of the mission file's ``pod`` section (degrees, seconds)."""

    hfov_min_deg: float
    hfov_max_deg: float
    aspect_ratio: float = Field(description="image width / height")
    max_rate_deg_s: float
    zoom_full_range_s: float


class MissionDefaults(BaseModel):
    """What the server assumes for a mission field that is left out (the paper's table)."""

    uav: UavDefaults
    search: SearchDefaults
    pod: PodDefaults


class ConsoleConfig(BaseModel):
    """What the console needs from the server at start-up (degrees at this edge)."""

    version: str
    link: str = Field(description="the server's link: 'sim' or 'mavlink'")
    modes: list[ModeInfo] = Field(description="the supervisor's modes, in the order of the mode machine")
    confidence_min: float = Field(description="tau_c, the visual-confidence threshold of a detection")
    defaults: MissionDefaults
