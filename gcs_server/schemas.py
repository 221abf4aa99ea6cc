"""Wire schemas of the HTTP API (degrees and metres at this edge), split by direction."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

from auslun_core.supervision.modes import Mode
from auslun_core.supervision.run import RunState, ScanProgressState, TrackState

#: the mission document of the OpenAPI document (components, :mod:`gcs_server.openapi`)
MissionDocumentRef = WithJsonSchema({"allOf": [{"$ref": "#/components/schemas/MissionDocument"}]})


class MissionPublic(BaseModel):
    """A stored mission: ``mission`` is its document in file form (defaults filled in)."""

    id: str
    name: str
    created_at: float = Field(description="Unix time, s")
    updated_at: float = Field(description="Unix time, s")
    mission: Annotated[dict[str, Any], MissionDocumentRef]


class MissionSummary(BaseModel):
    id: str
    name: str
    created_at: float
    updated_at: float


class RunCreate(BaseModel):
    """Start a run of a stored mission: its seed, and the simulated world (the scenario file
    without its mission; default: a random target, the default dock, no traffic or fault)."""

    model_config = ConfigDict(extra="forbid")
    mission_id: str = Field(min_length=1, max_length=64)
    seed: int = Field(default=1, ge=0, le=2**31 - 1)
    scenario: Annotated[dict[str, Any] | None, WithJsonSchema(
        {"anyOf": [{"$ref": "#/components/schemas/ScenarioWorld"}, {"type": "null"}]})] = None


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
    mission_name: str | None = Field(default=None, description="the run's mission's name (None if it was deleted)")
    time_to_handoff_s: float | None = Field(default=None, description="mission time to the handoff (finished runs)")
    target_error_m: float | None = Field(default=None, description="target error at the handoff against the "
                                         "simulator's truth (simulated runs)")
    recoveries: int | None = Field(default=None, description="USV recoveries in the run (finished runs)")
    recoveries_succeeded: int | None = Field(default=None, description="of which the USV was found again")
    mission_time_s: float | None = Field(default=None, description="mission time the run lasted (finished runs)")
    modes: list[dict[str, Any]] = []
    summary: dict[str, Any] | None = None
    snapshot: StateMessage | None = Field(default=None, description="the live state, while the run is active")


class Health(BaseModel):
    status: str = Field(description="ok, or degraded while the store's writes fail (see storage)")
    version: str
    link: str = "sim"
    vehicle: dict[str, Any] | None = None
    storage: dict[str, Any] | None = Field(default=None, description="the store: ok (no write failed in the last "
                                           "30 s), writes_ok (the newest write succeeded), failed_writes, last_error, "
                                           "last_error_at (Unix s), free_bytes, pending_writes, writer_errors")
    stream: dict[str, Any] | None = Field(default=None, description="the state stream: viewers, published, "
                                          "delivered, replaced (unsent, by a newer state in a viewer's mailbox)")


class ModeInfo(BaseModel):
    """One supervisor mode as the console shows it."""

    name: str = Field(description="the mode's name, as events, runs and the state stream carry it")
    colour: str = Field(description="CSS hex colour of the mode badge, timeline and legend")
    terminal: bool = Field(description="a run ends in this mode (DONE, ABORTED)")
    label: str = Field("", description="the mode in plain words, as the console shows it")
    description: str = Field("", description="what the system does in this mode, in one sentence")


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


# ------------------------------------------------------------------------------ the plan
class FootprintOut(BaseModel):
    """One plan segment's footprint on the water, as the map draws it: the annular sector between
    the ground ranges of the image's bottom and top edge centres (``near_m`` .. ``far_m``, from
    the segment's pitch, its vertical FOV and the UAV altitude: the planner's band) over the yaws
    the optical axis sweeps (degrees counter-clockwise from +x, east, in flown order).  Every
    point of it is seen by the image's centre column during the sweep."""

    segment: int = Field(ge=0, description="index of the segment in flown order (the live state's scan.segment)")
    ring: int = Field(ge=0, description="index of the ring in the plan's rings (far to near)")
    chain: int = Field(ge=0, description="index of the continuous sweep within the ring")
    near_m: float = Field(ge=0, description="ground range of the image's bottom edge centre, m")
    far_m: float = Field(ge=0, description="ground range of the image's top edge centre, m (capped: far_capped)")
    axis_m: float = Field(ge=0, description="ground range of the image centre (the optical axis), m, at most the cap")
    far_capped: bool = Field(description="the top edge reaches the horizon or beyond the cap (1.05 times the "
                                         "polygon's farthest range from the UAV, + 1 m): far_m is the cap")
    yaw_start_deg: float = Field(description="optical-axis yaw where the sweep starts, deg CCW from +x")
    yaw_end_deg: float = Field(description="optical-axis yaw where the sweep ends, deg CCW from +x (unwrapped)")
    pitch_deg: float
    hfov_deg: float
    vfov_deg: float
    polygon_xy_m: list[list[float]] = Field(description="outline of the sector in the local frame (x east, y "
                                                        "north, m): outer arc start -> end, inner arc back")


class PlanOut(BaseModel):
    """The plan document of ``auslun plan --json --baseline`` (README "Plan output"; every
    field of it is kept) with the footprints of the plan's segments for the map."""

    model_config = ConfigDict(extra="allow")
    footprints: list[FootprintOut] = Field(description="one per segment of the plan, in flown order")


# ------------------------------------------------------------------------------ the live state
class PodOut(BaseModel):
    """Pod feedback: pitch positive down, yaw positive left of the UAV's nose, HFOV (degrees)."""

    pitch_deg: float
    yaw_deg: float
    hfov_deg: float


class AttitudeOut(BaseModel):
    """The UAV's attitude (degrees): roll, pitch (positive nose down), yaw counter-clockwise from
    east (the local frame's convention; the console shows it as a compass heading)."""

    roll_deg: float
    pitch_deg: float
    yaw_deg: float


class PositionOut(BaseModel):
    """A position in the local ENU frame (metres)."""

    x_m: float
    y_m: float
    z_m: float


class TrackOut(BaseModel):
    """A track estimate in the local ENU frame: position (m), velocity (m/s), the horizontal
    sigma (m), the 1-sigma ellipse (semi-axes in m, orientation in degrees counter-clockwise
    from +x) and the horizontal covariance (m^2)."""

    x_m: float
    y_m: float
    z_m: float
    vx_m_s: float
    vy_m_s: float
    sigma_xy_m: float
    ellipse_m: list[float] = Field(min_length=2, max_length=2)
    ellipse_angle_deg: float
    cov_xy_m2: list[list[float]]
    predicted: bool = Field(default=False, description="carried forward out of view, its covariance growing")
    velocity_sigma_m_s: float | None = None
    moving_probability: float | None = Field(
        default=None, ge=0.0, le=1.0,
        description="the probability that the vessel moves (the target's stationary + constant-velocity IMM); "
                    "null for a one-model track")
    measured_t_s: float | None = Field(default=None, description="mission time of the track's last measurement, s")
    age_s: float | None = Field(default=None, ge=0, description="mission time since that measurement, s (how "
                                "old what the estimate knows is; it is predicted since)")


class NavigationOut(BaseModel):
    """The command sent to the USV: heading (degrees counter-clockwise from +x, i.e. east) with
    its sigma, the distance to the point it aims at (m), and that point: where the USV at cruise
    speed meets the target (local ENU, m), in how long (s) and how uncertain (sigma, m)."""

    heading_deg: float
    heading_sigma_deg: float
    distance_m: float
    intercept_xy_m: list[float] | None = Field(default=None, min_length=2, max_length=2)
    time_to_go_s: float | None = None
    intercept_sigma_m: float | None = None


class TruthOut(BaseModel):
    """Ground truth of a simulated run (horizontal positions in the local ENU frame, m)."""

    target_xy_m: list[float] = Field(min_length=2, max_length=2)
    usv_xy_m: list[float] = Field(min_length=2, max_length=2)


class LinkOut(BaseModel):
    """A MAVLink run's link health: the UAV link alive (None before the first frame), the
    camera frames the supervisor has stepped on, and the pod fault (another controller)."""

    ok: bool | None
    frames: int
    pod_fault: str | None = Field(default=None, description="why the pod is not following us (another "
                                  "controller took, moved or zoomed it); the supervisor holds meanwhile")


class ScanProgressOut(BaseModel):
    """Where the scan plan stands: the segment being flown (an index into the plan's segments
    in flown order, the ``segment`` of ``POST /api/plan``'s ``footprints``; their count once the
    pass is complete), the fraction of its yaw span swept from its start yaw (0..1, the
    nominal sweep yaw), and the complete passes flown before this one."""

    segment: int = Field(ge=0)
    swept_fraction: float = Field(ge=0, le=1)
    passes: int = Field(ge=0)


class RecentEvent(BaseModel):
    """An event of the run since the previous state message (mission time in s)."""

    t_s: float
    kind: str
    reason: str


class StateMessage(BaseModel):
    """The live state the server streams on ``/ws/state`` and serves at ``GET /api/state``:
    one message type, built from the core's :class:`auslun_core.supervision.run.RunState` (SI
    units, radians) at this edge (degrees, metres, seconds)."""

    type: Literal["state"] = "state"
    status: Literal["idle", "running", "completed", "aborted", "interrupted"] = Field(
        description="idle: no run; running; completed, aborted or interrupted (the server stopped it): the "
                    "run's last state")
    run_id: str | None = None
    t_s: float | None = Field(default=None, description="mission time on the drivers' clock, s")
    wall_time: float = Field(description="server time of the message, Unix s")
    mode: Mode | None = None
    plan_progress: float | None = Field(default=None, ge=0, le=1, description="fraction of the scan plan flown")
    scan: ScanProgressOut | None = Field(default=None, description="the segment flown and how far it is swept")
    pod: PodOut | None = None
    uav: PositionOut | None = None
    uav_attitude: AttitudeOut | None = None
    target: TrackOut | None = None
    usv: TrackOut | None = None
    usv_target_distance_m: float | None = None
    navigation: NavigationOut | None = None
    truth: TruthOut | None = Field(default=None, description="simulated runs only")
    link: LinkOut | None = Field(default=None, description="MAVLink runs only")
    events: list[RecentEvent] = []
    seq: int | None = Field(default=None, ge=1, description="the stream's message number (1, 2, ... from the server's "
                            "start; a gap: messages replaced in this client's one-slot mailbox before it took them); "
                            "none on the state sent at connection and on GET /api/state")

    @classmethod
    def idle(cls, wall_time: float) -> StateMessage:
        """The state while no run is active."""
        return cls(status="idle", wall_time=wall_time)

    @classmethod
    def of_run(cls, st: RunState, *, status: str, run_id: str, wall_time: float,
               events: list[dict[str, Any]]) -> StateMessage:
        """The wire message of a run's state (radians -> degrees here, and only here)."""
        pod = None if st.pod is None else PodOut(pitch_deg=math.degrees(st.pod.pitch_rad),
                                                 yaw_deg=math.degrees(st.pod.yaw_rad),
                                                 hfov_deg=math.degrees(st.pod.hfov_rad))
        uav = None if st.uav_position_m is None else PositionOut(
            x_m=st.uav_position_m[0], y_m=st.uav_position_m[1], z_m=st.uav_position_m[2])
        att = None if st.uav_attitude_rad is None else AttitudeOut(
            roll_deg=math.degrees(st.uav_attitude_rad[0]), pitch_deg=math.degrees(st.uav_attitude_rad[1]),
            yaw_deg=math.degrees(st.uav_attitude_rad[2]))
        n = st.navigation
        nav = None if n is None else NavigationOut(
            heading_deg=math.degrees(n.heading_rad), heading_sigma_deg=math.degrees(n.heading_sigma_rad),
            distance_m=n.distance_m, intercept_xy_m=None if n.intercept_xy_m is None else list(n.intercept_xy_m),
            time_to_go_s=n.time_to_go_s, intercept_sigma_m=n.intercept_sigma_m)
        truth = None if st.truth is None else TruthOut(target_xy_m=list(st.truth.target_xy_m),
                                                       usv_xy_m=list(st.truth.usv_xy_m))
        link = None if st.link is None else LinkOut(ok=st.link.ok, frames=st.link.frames, pod_fault=st.link.pod_fault)
        return cls(status=status, run_id=run_id, t_s=st.t_s, wall_time=wall_time,  # type: ignore[arg-type]
                   mode=st.mode, plan_progress=st.plan_progress, pod=pod, uav=uav, uav_attitude=att,
                   target=_track(st.target, st.t_s), usv=_track(st.usv, st.t_s),
                   usv_target_distance_m=st.usv_target_distance_m, navigation=nav,
                   truth=truth, link=link, scan=_scan(st.scan), events=[RecentEvent(**e) for e in events])


def _scan(s: ScanProgressState | None) -> ScanProgressOut | None:
    return None if s is None else ScanProgressOut(segment=s.segment, swept_fraction=s.swept_fraction,
                                                  passes=s.passes)


def _track(t: TrackState | None, now_s: float) -> TrackOut | None:
    if t is None:
        return None
    m = t.measured_t_s
    return TrackOut(x_m=t.position_m[0], y_m=t.position_m[1], z_m=t.position_m[2], vx_m_s=t.velocity_m_s[0],
                    vy_m_s=t.velocity_m_s[1], sigma_xy_m=t.sigma_xy_m, ellipse_m=list(t.ellipse_axes_m),
                    ellipse_angle_deg=math.degrees(t.ellipse_angle_rad),
                    cov_xy_m2=[list(row) for row in t.cov_xy_m2], predicted=t.predicted,
                    velocity_sigma_m_s=t.velocity_sigma_m_s if math.isfinite(t.velocity_sigma_m_s) else None,
                    moving_probability=t.moving_probability, measured_t_s=m,
                    age_s=None if m is None else max(now_s - m, 0.0))


RunPublic.model_rebuild()  # its snapshot is a StateMessage, defined after it


class RunRecord(BaseModel):
    """What the console's replay of a run needs (``GET /api/runs/{id}/record``): the recorded
    states (the state message's ``t_s``, ``mode``, ``plan_progress``, ``scan``, ``pod``, ``uav``,
    ``uav_attitude``, ``target``, ``usv``, ``usv_target_distance_m``, ``navigation``, ``truth``,
    ``link`` where the run had them; floats to 3 decimals, no covariance matrix), in mission time
    order, with the run's events and mode changes."""

    run_id: str
    status: str
    mission_id: str
    duration_s: float = Field(description="mission time of the last recorded state (0 without one), s")
    rate_hz: float = Field(description="nominal recorded states per mission second (lower for a very long run)")
    states: list[dict[str, Any]]
    events: list[dict[str, Any]] = Field(description="the run's events (t_s, kind, reason and their data)")
    modes: list[dict[str, Any]] = Field(description="the mode changes: t, mode (the new one), reason")


class FrameIndex(BaseModel):
    """The camera-view frames recorded of a run for the replay (``GET /api/runs/{id}/frames``), as
    parallel lists in mission time order; each frame is read by its time from
    ``GET /api/runs/{id}/frames/{t_s}``."""

    run_id: str
    count: int = Field(description="frames recorded")
    t_s: list[float] = Field(description="mission time of each frame, s (increasing)")
    frame_id: list[int] = Field(description="the camera view's frame id of each frame")
    bytes_total: int = Field(description="JPEG bytes of all the frames")
