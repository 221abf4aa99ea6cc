"""GET /api/config: what the console takes from the server at start-up instead of copying it.

The supervisor's modes in the order of the mode machine with their colours
(:mod:`auslun_core.supervision`), the mission defaults the form shows as placeholders (the
paper's table, :mod:`auslun_core.params`; the few defaults that are not in the table come from
the mission dataclasses) and the server's link.  Degrees at this edge, as in mission files.
"""

from __future__ import annotations

import math

from fastapi import APIRouter, Request

from auslun_core import __version__, params
from auslun_core.mission import PodParams, SearchParams
from auslun_core.supervision import MODE_COLOURS, MODE_LABELS, TERMINAL_MODES, Mode
from gcs_server.schemas import ConsoleConfig, MissionDefaults, ModeInfo, PodDefaults, SearchDefaults, UavDefaults

router = APIRouter(prefix="/api", tags=["config"])


def _deg(rad: float) -> float:
    """Degrees for the form, without the last-bit noise of a radians round trip."""
    return round(math.degrees(rad), 9)


def mission_defaults() -> MissionDefaults:
    """The value the server assumes for each mission field the form may leave empty."""
    search, pod = SearchParams(), PodParams()
    x, y, z = params.UAV_POSITION_M
    return MissionDefaults(
        uav=UavDefaults(x=x, y=y, z=z),
        search=SearchDefaults(
            yaw_center_deg=_deg(search.yaw_center_rad), yaw_span_deg=params.YAW_SPAN_DEG,
            target_length_m=params.TARGET_LENGTH_M, min_width_fraction=params.MIN_WIDTH_FRACTION,
            ring_overlap=params.RING_OVERLAP, in_view_time_s=params.IN_VIEW_TIME_S,
            pointing_margin_deg=_deg(search.pointing_margin_rad), pitch_max_deg=_deg(search.pitch_max_rad)),
        pod=PodDefaults(
            hfov_min_deg=params.HFOV_MIN_DEG, hfov_max_deg=params.HFOV_MAX_DEG, aspect_ratio=params.ASPECT_RATIO,
            max_rate_deg_s=_deg(pod.max_rate_rad_s), zoom_full_range_s=pod.zoom_full_range_s),
    )


def console_config(link: str) -> ConsoleConfig:
    modes = [ModeInfo(name=m.value, colour=MODE_COLOURS[m], terminal=m in TERMINAL_MODES, label=MODE_LABELS[m][0],
                      description=MODE_LABELS[m][1]) for m in Mode]
    return ConsoleConfig(version=__version__, link=link, modes=modes, confidence_min=params.CONFIDENCE_MIN,
                         defaults=mission_defaults())


@router.get("/config")
def config(request: Request) -> ConsoleConfig:
    """The console's configuration: modes and their colours, mission defaults, the link.

    Open (no bearer token), like the other read-only GET routes: it holds nothing secret, and
    the console needs it before the operator has entered the token.
    """
    return console_config(request.app.state.settings.link)
