"""``auslun bench ...``: benchmarks that print figures anyone can rerun, one module per
benchmark, each with its command and its parser.

    auslun bench plan [MISSION ...] [--repeat N] [--json] [--markdown] [--plot-dir DIR]
    auslun bench estimate [--runs N] [--seed S] [--json] [--write-logs DIR] [--plot FILE.png]
    auslun bench link [--scenario S] [--seed N] [--transports T,..] [--autopilots A,..] [--router mavproxy] [--json]
    auslun bench mission [SCENARIO ...] [--repeat N] [--seed N] [--json]
    auslun bench serve [--clients N ...] [--duration S] [--rest-requests N] [--json]
    auslun bench vision [--frames N] [--seed S] [--codec h264|h265|none] [--bitrate BPS] [--json]
    auslun bench video [--frames N] [--bitrate B] [--rate HZ] [--duration S] [--json]
    auslun bench api [--seed S] [--max-examples N] [--phases P,..] [--workers N] [--json]
    auslun bench crash [--kills N] [--seed S] [--speed X] [--json]
    auslun bench soak [--mission-time S] [--speed X] [--viewers N] [--json]
    auslun bench fuzz [--packets N] [--video-packets N] [--parts mavlink,video,disk] [--json]

Role: part of the command-line edge.  Benchmarks read the wall clock, start processes and
open sockets; they print through :func:`auslun_core.cli.common.emit` (degrees, a table or
JSON) and exit with code 2 and a message naming the field or flag on bad input.  They may
import anything: the core, the drivers, :mod:`gcs_server` and :mod:`auslun_core.cli.common` /
:mod:`auslun_core.cli.plotting`; nothing in the core, the drivers or :mod:`gcs_server` imports
them.
"""

from __future__ import annotations

from typing import Any


def add_parsers(bench_sub: Any) -> None:
    """Register every ``auslun bench`` sub-command, in the order ``--help`` lists them."""
    from auslun_core.cli.bench import api, crash, estimation, fuzz, mission, plan, serve, soak, video, vision

    plan.add_parsers(bench_sub)
    estimation.add_parsers(bench_sub)
    mission.add_parsers(bench_sub)  # link, mission
    serve.add_parsers(bench_sub)
    vision.add_parsers(bench_sub)
    video.add_parsers(bench_sub)
    api.add_parsers(bench_sub)
    crash.add_parsers(bench_sub)  # the reliability evidence: crash, soak, fuzz
    soak.add_parsers(bench_sub)
    fuzz.add_parsers(bench_sub)
