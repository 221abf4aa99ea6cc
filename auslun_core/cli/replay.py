"""``auslun replay RUN.tlog``: re-run the GCS side of a recorded MAVLink run (the drivers, the
estimators and the supervisor) offline on its tlog, and print the mode timeline and the
estimates (:mod:`auslun_core.drivers.mavlink.replay`).  Part of the command-line edge (prints,
degrees, exit code 2 with a message naming the file or flag).

The run's manifest is the tlog's name with ``.json`` (the server writes both into
``DATA/runs/``; ``GET /api/runs/{id}/link.tlog`` and ``run.json``), or ``--run FILE``.  Where the
manifest holds the live run's timeline (a run that ended), the table shows each change's
recorded time and the difference.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from auslun_core.cli.common import CliError, emit


def _manifest(tlog: Path, given: str | None) -> tuple[Path, Any]:
    from auslun_core.drivers.mavlink.replay import RunManifest

    path = Path(given) if given is not None else tlog.with_suffix(".json")
    if not path.is_file():
        if given is not None:
            raise CliError(f"--run: no such file: {given}")
        raise CliError(f"{tlog}: no run manifest beside it ({path.name}): the server writes it as "
                       f"DATA/runs/<run id>.json (GET /api/runs/<run id>/run.json); name it with --run FILE")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CliError(f"{path}: not a run manifest: {exc}") from exc
    try:
        return path, RunManifest.from_dict(doc)
    except ValueError as exc:
        raise CliError(f"{path}: {exc}") from exc


def _xy(e: dict[str, Any] | None) -> str:
    if e is None:
        return "none"
    return f"x {e['x_m']:.1f} m, y {e['y_m']:.1f} m (sigma {e['sigma_xy_m']:.2f} m)"


def cmd_replay(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from auslun_core.drivers.mavlink.replay import replay_run, timeline_differences
    from auslun_core.mission import MissionError

    tlog = Path(args.tlog)
    if not tlog.is_file():
        raise CliError(f"{args.tlog}: no such file")
    _, manifest = _manifest(tlog, args.run)
    with tqdm(total=100, desc=f"replay {tlog.name}", unit="%", file=sys.stderr, disable=args.no_progress,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} %") as bar:
        def progress(pct: float) -> None:
            bar.n = min(max(pct, 0.0), 100.0)
            bar.refresh()

        try:
            rep = replay_run(tlog, manifest, progress=progress)
        except MissionError as exc:
            raise CliError(f"{args.run or tlog.with_suffix('.json')}: scenario.{exc}") from exc
        except (OSError, ValueError) as exc:
            raise CliError(str(exc)) from exc
    doc = rep.to_dict()
    recorded = manifest.recorded
    if recorded is not None:
        doc["recorded"] = {"modes": recorded.get("modes"), "outcome": recorded.get("outcome"),
                           **timeline_differences(doc["modes"], recorded.get("modes") or [])}
    if args.json:
        emit(json.dumps(doc, indent=2, default=float))
        return 0
    rec_counts = rep.records
    emit(f"replay of run {manifest.run_id} ({tlog.name}: {rec_counts['received']} packets received, "
         f"{rec_counts['sent']} sent, {rep.step_records} steps recorded, {rep.tlog_span_s:.1f} s of link)")
    if not rep.started:
        emit("the run's start is not in this tlog: nothing was stepped")
    elif not rep.ended:
        emit("the tlog ends before the replayed run did (its outcome below is where it stood)")
    emit(f"{rep.result.outcome} after {rep.result.sim_time_s:.1f} s of mission time, {rep.frames} frames stepped on"
         + (f"; the live run: {recorded.get('outcome') or recorded.get('status')}" if recorded is not None else ""))
    rec_modes = [m for m in (recorded or {}).get("modes") or [] if m.get("reason") != "initial"]
    same = recorded is not None and doc["recorded"]["same_modes"]
    emit(f"{'t_s':>8}  {'recorded':>8}  {'dt_s':>6}  {'mode':<13} reason")
    for i, m in enumerate(x for x in doc["modes"] if x["reason"] != "initial"):
        if same:
            r = rec_modes[i]["t"]
            emit(f"{m['t']:>8.2f}  {r:>8.2f}  {m['t'] - r:>+6.2f}  {m['mode']:<13} {m['reason']}")
        else:
            emit(f"{m['t']:>8.2f}  {'-':>8}  {'-':>6}  {m['mode']:<13} {m['reason']}")
    if recorded is not None and not same:
        emit("the replayed modes differ from the live run's: " + " -> ".join(m["mode"] for m in rec_modes))
    elif recorded is not None:
        dt = doc["recorded"]["max_abs_dt_s"]
        emit(f"same modes in the same order as the live run; largest time difference {dt:.3f} s")
    emit(f"target estimate: {_xy(rep.estimates['target'])}")
    emit(f"USV estimate: {_xy(rep.estimates['usv'])}")
    tth = rep.result.time_to_handoff_s
    emit(f"time to handoff {'-' if tth is None or not math.isfinite(tth) else f'{tth:.1f} s'}")
    if rep.step_mismatches:
        emit(f"warning: at {rep.step_mismatches} recorded steps the drivers did not have the recorded frame",
             err=True)
    return 0


def add_parsers(sub: Any) -> None:
    """Register ``auslun replay``."""
    r = sub.add_parser("replay", help="re-run a recorded MAVLink run from its .tlog",
                       description="Re-run the GCS side of a recorded MAVLink run (drivers, estimators, supervisor) "
                                   "offline from its .tlog and print the mode timeline and the estimates.")
    r.add_argument("tlog", metavar="FILE.tlog", help="the run's tlog (DATA/runs/<run id>.tlog)")
    r.add_argument("--run", metavar="FILE.json", help="the run's manifest (default: FILE.json beside the tlog)")
    r.add_argument("--json", action="store_true", help="print one JSON object (modes, outcome, as simulate --json)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    r.set_defaults(func=cmd_replay)


__all__ = ["add_parsers", "cmd_replay"]
