"""``auslun remote``: a thin client of a running server's API, for scripts.

    auslun remote missions add FILE [--name NAME] [--origin LAT,LON[,ALT]]
    auslun remote missions list
    auslun remote runs start MISSION_ID [--seed N] [--scenario FILE]
    auslun remote runs abort RUN_ID
    auslun remote runs watch RUN_ID [--interval S]

Each takes ``--server URL`` (default http://127.0.0.1:8000, or ``AUSLUN_SERVER``), ``--json``
(the server's JSON instead of the readable lines) and, for what needs the operator's token,
``--token`` (else ``AUSLUN_TOKEN``, else the token file of ``--data-dir``: ``AUSLUN_DATA_DIR``
or ./var, as ``auslun serve`` keeps it).

Decisions:

* ``missions add`` sends the file as it is: ``.json`` as the mission file (the server validates it
  as ``auslun plan`` does), ``.geojson`` and ``.kml`` by their content types with ``--origin``
  as the origin's query parameters (required for them).
* ``runs watch`` polls ``GET /api/runs/{id}`` (every ``--interval`` s, 0.5 by default) and prints
  each new entry of the run's mode timeline (mission time, mode, reason): the timeline is the
  run's record, so no change is missed between polls, whatever the stream would have sent.  It
  ends when the run does: exit code 0 for a handoff (DONE), 1 for any other end (aborted,
  timeout, interrupted).
* Exit codes: 0 success; 1 a watched run ended without a handoff; 2 bad input (the file, an
  option) or an HTTP 4xx (the message names each field and reason of a 422); 3 the server
  unreachable or failing (5xx).

Part of the command-line edge: prints through :func:`auslun_core.cli.common.emit`; httpx as the
HTTP client.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from auslun_core.cli.common import EXIT_BAD_INPUT, CliError, emit

DEFAULT_SERVER = "http://127.0.0.1:8000"
EXIT_RUN_FAILED = 1
EXIT_SERVER = 3
GEOJSON_TYPE = "application/geo+json"
KML_TYPE = "application/vnd.google-earth.kml+xml"
#: run statuses after which nothing changes
FINAL = ("completed", "aborted", "interrupted")


class ServerError(Exception):
    """The server could not be reached or failed (5xx): exit code 3."""


# ------------------------------------------------------------------------------------- client
def _token(args: argparse.Namespace) -> str:
    if args.token:
        return str(args.token)
    env = os.environ.get("AUSLUN_TOKEN")
    if env:
        return env
    data_dir = Path(args.data_dir or os.environ.get("AUSLUN_DATA_DIR") or "var")
    path = data_dir / "token"
    try:
        return path.read_text().strip()
    except OSError as exc:
        raise CliError(f"--token: none given, no AUSLUN_TOKEN, and the token file {str(path)!r} cannot be read "
                       f"({exc.strerror or exc})") from None


def _describe_error(status: int, body: Any) -> str:
    """The server's refusal in one line: each field and reason of a 422, else its message."""
    detail = body.get("detail") if isinstance(body, dict) else None
    if isinstance(detail, list) and detail:
        parts = [f"{d.get('field', '?')}: {d.get('reason', d.get('msg', ''))}" for d in detail if isinstance(d, dict)]
        return f"HTTP {status}: " + "; ".join(parts)
    if isinstance(detail, str):
        hint = " (--token, AUSLUN_TOKEN or the data directory's token file)" if status == 401 and \
            "token" not in detail else ""
        return f"HTTP {status}: {detail}{hint}"
    return f"HTTP {status}"


def request(args: argparse.Namespace, method: str, path: str, *, auth: bool = False, **kw: Any) -> Any:
    """One API call; its JSON (None for 204).  4xx: CliError (exit 2); unreachable or 5xx:
    ServerError (exit 3)."""
    import httpx

    headers = dict(kw.pop("headers", {}))
    if auth:
        headers["Authorization"] = f"Bearer {_token(args)}"
    url = args.server.rstrip("/") + path
    try:
        r = httpx.request(method, url, headers=headers, timeout=args.timeout, **kw)
    except httpx.HTTPError as exc:
        raise ServerError(f"cannot reach the server at {args.server}: {exc}") from None
    try:
        body = r.json() if r.content else None
    except ValueError:
        body = r.text
    if r.status_code >= 500:
        raise ServerError(f"the server failed: {_describe_error(r.status_code, body)}")
    if r.status_code >= 400:
        raise CliError(_describe_error(r.status_code, body))
    return body


def _print(args: argparse.Namespace, obj: Any, text: str) -> None:
    emit(json.dumps(obj, indent=2) if args.json else text)


# ------------------------------------------------------------------------------------ commands
def _origin(raw: str | None) -> dict[str, float]:
    if raw is None:
        return {}
    try:
        vals = [float(v) for v in raw.split(",")]
    except ValueError:
        raise CliError(f"--origin: expected LAT,LON or LAT,LON,ALT in degrees and metres, got {raw!r}") from None
    if len(vals) not in (2, 3):
        raise CliError(f"--origin: expected LAT,LON or LAT,LON,ALT, got {raw!r}")
    out = {"origin_lat": vals[0], "origin_lon": vals[1]}
    if len(vals) == 3:
        out["origin_alt"] = vals[2]
    return out


def cmd_missions_add(args: argparse.Namespace) -> int:
    path = Path(args.file)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CliError(f"FILE: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    ext = path.suffix.lower()
    ctype = {".geojson": GEOJSON_TYPE, ".kml": KML_TYPE}.get(ext, "application/json")
    params: dict[str, Any] = _origin(args.origin)
    if ctype != "application/json" and not params:
        raise CliError(f"--origin: a {ext} polygon needs the geodetic origin of the local frame (LAT,LON[,ALT])")
    if args.name is not None:
        params["name"] = args.name
    m = request(args, "POST", "/api/missions", auth=True, content=raw, params=params,
                headers={"Content-Type": ctype})
    n = len(m["mission"].get("polygon", []))
    _print(args, m, f"mission {m['id']} stored: {m['name']!r}, {n} vertices")
    return 0


def cmd_missions_list(args: argparse.Namespace) -> int:
    missions = request(args, "GET", "/api/missions")
    if args.json:
        emit(json.dumps(missions, indent=2))
        return 0
    if not missions:
        emit("no mission stored")
    for m in missions:
        updated = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(m["updated_at"]))
        emit(f"{m['id']}  {updated}  {m['name']}")
    return 0


def cmd_runs_start(args: argparse.Namespace) -> int:
    body: dict[str, Any] = {"mission_id": args.mission_id, "seed": args.seed}
    if args.scenario:
        try:
            body["scenario"] = json.loads(Path(args.scenario).read_text())
        except OSError as exc:
            raise CliError(f"--scenario: cannot read {args.scenario!r}: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise CliError(f"--scenario: not valid JSON: {exc.msg} at line {exc.lineno}") from None
    r = request(args, "POST", "/api/runs", auth=True, json=body)
    _print(args, r, f"run {r['id']} started on mission {r['mission_id']} (seed {r['seed']})")
    return 0


def cmd_runs_abort(args: argparse.Namespace) -> int:
    r = request(args, "POST", f"/api/runs/{args.run_id}/abort", auth=True)
    _print(args, r, f"run {args.run_id}: {r['status']}")
    return 0


def _run_line(run: dict[str, Any]) -> str:
    parts = [f"run {run['id']}: {run['status']}"]
    if run.get("outcome"):
        parts.append(f"outcome {run['outcome']}")
    if run.get("time_to_handoff_s") is not None:
        parts.append(f"handoff at {run['time_to_handoff_s']:.1f} s")
    if run.get("target_error_m") is not None:
        parts.append(f"target error {run['target_error_m']:.1f} m")
    if run.get("recoveries") is not None:
        parts.append(f"recoveries {run.get('recoveries_succeeded', 0)}/{run['recoveries']}")
    return ", ".join(parts)


def cmd_runs_watch(args: argparse.Namespace) -> int:
    if not args.interval > 0:
        raise CliError(f"--interval: must be > 0 s, got {args.interval:g}")
    seen = 0
    while True:
        run = request(args, "GET", f"/api/runs/{args.run_id}")
        modes = run.get("modes") or []
        for m in modes[seen:]:
            if args.json:
                emit(json.dumps({"run_id": run["id"], **m}), flush=True)
            else:
                t = m.get("t")
                emit(f"{'?' if t is None else f'{t:8.1f}'} s  {m.get('mode') or '?':<14} {m.get('reason') or ''}",
                     flush=True)
        seen = len(modes)
        if run["status"] in FINAL:
            emit(json.dumps(run, indent=2) if args.json else _run_line(run), flush=True)
            return 0 if run.get("outcome") == "handoff" else EXIT_RUN_FAILED
        time.sleep(args.interval)


# --------------------------------------------------------------------------------------- parser
def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--server", default=os.environ.get("AUSLUN_SERVER", DEFAULT_SERVER),
                   help=f"the server's URL (default {DEFAULT_SERVER}, AUSLUN_SERVER)")
    p.add_argument("--token", help="the operator's bearer token (default AUSLUN_TOKEN, else <data dir>/token)")
    p.add_argument("--data-dir", help="where the token file is (default AUSLUN_DATA_DIR, else ./var)")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for each answer (default 60)")
    p.add_argument("--json", action="store_true", help="print the server's JSON")


def run_remote(args: argparse.Namespace) -> int:
    """The verb's command; a ServerError is a message and exit code 3 (a CliError is main's: 2)."""
    try:
        return int(args.remote_func(args))
    except ServerError as exc:
        emit(f"error: {exc}", err=True)
        return EXIT_SERVER


def add_parsers(sub: Any) -> None:
    """Register ``auslun remote`` and its commands."""
    r = sub.add_parser("remote", help="a thin client of a running server (missions, runs)",
                       description="Talk to a running `auslun serve`: store missions, start, abort and watch runs. "
                                   "Exit codes: 0 success, 1 a watched run ended without a handoff, 2 bad input or "
                                   "HTTP 4xx, 3 server unreachable or 5xx.")
    groups = r.add_subparsers(dest="remote_group", required=True, metavar="GROUP")

    m = groups.add_parser("missions", help="store and list missions", description="Store and list missions.")
    msub = m.add_subparsers(dest="remote_cmd", required=True, metavar="COMMAND")
    add = msub.add_parser("add", help="store a mission file (.json), a GeoJSON (.geojson) or a KML (.kml) polygon",
                          description="Store a mission: FILE as it is, its kind by its extension (.json: the mission "
                                      "file; .geojson, .kml: a polygon, with --origin).")
    add.add_argument("file", metavar="FILE")
    add.add_argument("--name", help="the mission's name (else the file's)")
    add.add_argument("--origin", metavar="LAT,LON[,ALT]",
                     help="geographic files: the local frame's origin (deg, deg, m), the UAV's hover point")
    _common(add)
    add.set_defaults(func=run_remote, remote_func=cmd_missions_add)
    ls = msub.add_parser("list", help="the stored missions", description="The stored missions: id, updated, name.")
    _common(ls)
    ls.set_defaults(func=run_remote, remote_func=cmd_missions_list)

    runs = groups.add_parser("runs", help="start, abort and watch runs", description="Start, abort and watch runs.")
    rsub = runs.add_subparsers(dest="remote_cmd", required=True, metavar="COMMAND")
    start = rsub.add_parser("start", help="start a run of a stored mission",
                            description="Start a run of a stored mission (one run at a time).")
    start.add_argument("mission_id", metavar="MISSION_ID")
    start.add_argument("--seed", type=int, default=1, help="the run's seed (default 1)")
    start.add_argument("--scenario", metavar="FILE", help="the simulated world as JSON (target, usv, traffic, "
                                                          "faults, duration_s)")
    _common(start)
    start.set_defaults(func=run_remote, remote_func=cmd_runs_start)
    abort = rsub.add_parser("abort", help="abort a run", description="Abort the active run.")
    abort.add_argument("run_id", metavar="RUN_ID")
    _common(abort)
    abort.set_defaults(func=run_remote, remote_func=cmd_runs_abort)
    watch = rsub.add_parser("watch", help="print a run's mode changes until it ends",
                            description="Print each mode change of a run (mission time, mode, reason) until it "
                                        "ends. Exit code 0 for a handoff, 1 for any other end.")
    watch.add_argument("run_id", metavar="RUN_ID")
    watch.add_argument("--interval", type=float, default=0.5, help="seconds between polls (default 0.5)")
    _common(watch)
    watch.set_defaults(func=run_remote, remote_func=cmd_runs_watch)


__all__ = ["EXIT_BAD_INPUT", "EXIT_RUN_FAILED", "EXIT_SERVER", "add_parsers", "request"]
