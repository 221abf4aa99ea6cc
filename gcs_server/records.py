"""The files of a MAVLink run beside the database, in ``DATA/runs/``:

=====================  ==========================================================================
file                   what
=====================  ==========================================================================
``<run id>.tlog``      every packet of the link both ways while the run went, after a few seconds
                       of what came before, and a step record per frame the run stepped on
                       (:mod:`auslun_core.drivers.mavlink.tlog`); ``GET /api/runs/{id}/link.tlog``
``<run id>.json``      the run manifest ``auslun replay`` needs besides the tlog
                       (:class:`~auslun_core.drivers.mavlink.replay.RunManifest`): written at the
                       start, again when an operator command is taken, and at the end with the
                       live modes and outcome; ``GET /api/runs/{id}/run.json``
``<run id>.ts``        the video as received (MPEG-TS), where a stream was received, up to
                       ``record_video_mb``; ``GET /api/runs/{id}/video.ts``
=====================  ==========================================================================

Runs on the simulator link have none of these (their record is the database's).  The files are
kept as long as the run's rows are; nothing here deletes them.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from auslun_core.drivers.mavlink.replay import RunManifest

RUNS_DIR = "runs"
_RUN_ID = re.compile(r"^[0-9a-f]{12}$")  # the store's run ids (uuid4 hex, 12 characters)


@dataclass(frozen=True)
class RunFiles:
    """The paths of one run's files (they may not exist)."""

    tlog: Path
    manifest: Path
    video: Path


def run_files(data_dir: Path, run_id: str) -> RunFiles:
    """The paths of run ``run_id``'s files.

    Raises:
        ValueError: not a run id (so that no other path can be named).
    """
    if not _RUN_ID.match(run_id):
        raise ValueError(f"run id: expected 12 hexadecimal digits, got {run_id!r}")
    base = data_dir / RUNS_DIR / run_id
    return RunFiles(base.with_suffix(".tlog"), base.with_suffix(".json"), base.with_suffix(".ts"))


def write_manifest(path: Path, manifest: RunManifest) -> None:
    """Write the run manifest atomically (a reader never sees half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest.to_dict(), indent=1, default=float) + "\n")
    os.replace(tmp, path)


__all__ = ["RUNS_DIR", "RunFiles", "run_files", "write_manifest"]
