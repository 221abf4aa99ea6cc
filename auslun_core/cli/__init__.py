"""The ``auslun`` command: the command-line edge of the ground-control station.

    auslun plan MISSION [--baseline] [--strategy auto|fixed|zoom] [--json] [--plot FILE.png]
    auslun estimate LOG.csv [-o EST.csv] [--mode paper|async] [--target laser|datalink] [--baseline direct|mean]
    auslun simulate [--scenario S] [--seed N] [--link sim|mavlink] [--json] [--log FILE.jsonl] [--plot FILE.png]
    auslun campaign [--scenario S] [--runs N] [--workers N] [--engine local|dask] [--json]
    auslun sim-vehicle [--scenario S] [--udp HOST:PORT] [--video tcp:HOST:PORT] [--write-templates DIR]
    auslun replay RUN.tlog [--run RUN.json] [--json]
    auslun serve [--host H] [--port P] [--link sim|mavlink] [--mavlink CONNECTION] [--video tcp:HOST:PORT]
                 [--tls-cert FILE --tls-key FILE | --insecure-http] [--require-token]
    auslun token rotate [--data-dir D] [--viewer]
    auslun cert [--out DIR] [--host NAME ...] [--days N]
    auslun remote missions add|list ..., auslun remote runs start|abort|watch ... [--server URL] [--json]
    auslun bench plan|estimate|link|mission|serve|vision|video|api|crash|soak|fuzz ...

MISSION is a mission JSON file or the name of a shipped case (yas, corridor, bay).

Role: the command-line edge, where people meet the core.  It parses flags, prints (only
through :func:`auslun_core.cli.common.emit`), shows degrees, and on bad input exits with code 2
and a message naming the field or flag (:class:`~auslun_core.cli.common.CliError`, or the
core's :class:`~auslun_core.mission.MissionError`).  This module only assembles the parser and
runs ``main``; one module per verb group registers its own sub-commands (``add_parsers``):

==================  ==========================================================================
module              commands
==================  ==========================================================================
``plan``            ``auslun plan``
``estimate``        ``auslun estimate``
``mission``         ``auslun simulate``, ``campaign``, ``sim-vehicle``
``replay``          ``auslun replay`` (a recorded MAVLink run re-run from its .tlog)
``serve``           ``auslun serve``
``security``        ``auslun token rotate``, ``auslun cert``
``remote``          ``auslun remote missions ...``, ``auslun remote runs ...`` (an HTTP client of a server)
``bench/``          every ``auslun bench ...`` (one module per benchmark)
``common``          the shared base: ``emit``, ``CliError``, the exit code, the machine line
``plotting``        the plan figure
``campaign_exec``   the campaign's process pool / Dask execution
==================  ==========================================================================

The verb modules import ``common``, ``plotting`` and ``campaign_exec`` from this package, never
each other.  The package may import anything: the core, the drivers and :mod:`gcs_server`;
nothing in the core, the drivers or :mod:`gcs_server` imports it.
"""

from __future__ import annotations

import argparse
import logging
import sys

from auslun_core import __version__
from auslun_core.cli.common import EXIT_BAD_INPUT, CliError, emit
from auslun_core.mission import MissionError


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``auslun`` parser with every sub-command (in the order ``--help`` lists them).

    The benchmarks' own parsers (and the video, vision and server stacks their modules
    import, a tenth of a second) are built only when ``argv`` names ``bench``, or when no
    ``argv`` is given: ``auslun simulate``, run hundreds of times by campaigns and timed by
    ``bench mission``, does not pay for them."""
    from auslun_core.cli import bench, estimate, mission, plan, remote, replay, security, serve

    ap = argparse.ArgumentParser(
        prog="auslun",
        description="AUSLUN ground-control station: pod-search planning and bearing-range estimation "
                    "for a fixed-hover UAV.",
    )
    ap.add_argument("--version", action="version", version=f"auslun {__version__}")
    ap.add_argument("-v", "--verbose", action="store_true", help="log debug messages to stderr")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    plan.add_parsers(sub)
    b = sub.add_parser("bench", help="benchmarks that print figures", description="Benchmarks that print figures.")
    bench_sub = b.add_subparsers(dest="bench", required=True, metavar="BENCH")
    estimate.add_parsers(sub)
    mission.add_parsers(sub)
    replay.add_parsers(sub)
    serve.add_parsers(sub)
    security.add_parsers(sub)
    remote.add_parsers(sub)
    if argv is None or "bench" in argv:
        bench.add_parsers(bench_sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command in ``argv`` (default: the process's arguments); its exit code."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    for name in ("repeat", "metrics_repeat", "runs", "workers"):
        if getattr(args, name, 1) is not None and getattr(args, name, 1) < 1:
            parser.error(f"--{name.replace('_', '-')}: must be >= 1")
    try:
        return int(args.func(args))
    except (MissionError, CliError) as exc:
        emit(f"error: {exc}", err=True)
        return EXIT_BAD_INPUT
