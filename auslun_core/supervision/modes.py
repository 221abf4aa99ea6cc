"""The supervisor's modes, its triggers and the transition table between them (the paper's
Algorithm 1 as data), the operator's commands, and the mode colours every view uses.

A test walks the table: one initial mode, every mode reachable, no trap mode, ABORTED
reachable from every non-terminal mode.  Pure: imports nothing but the standard library.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum


class Mode(StrEnum):
    """A mode of the supervisor; the value is the name the events, the API and the UI carry."""

    IDLE = "IDLE"
    SEARCH = "SEARCH"
    TRACK_TARGET = "TRACK_TARGET"
    CONFIRM = "CONFIRM"
    ACQUIRE_USV = "ACQUIRE_USV"
    GUIDE = "GUIDE"
    REVISIT_TARGET = "REVISIT_TARGET"
    RECOVER_USV = "RECOVER_USV"
    HANDOFF = "HANDOFF"
    MANUAL = "MANUAL"
    DONE = "DONE"
    ABORTED = "ABORTED"


class Trigger(StrEnum):
    """What moves the supervisor from one mode to another (the ``trigger`` of a mode event)."""

    START = "start"
    ABORT = "abort"
    TARGET_DETECTED = "target_detected"
    PLAN_COMPLETE = "plan_complete"
    TARGET_RANGED = "target_ranged"
    TARGET_LOST = "target_lost"
    TARGET_CONFIRMED = "target_confirmed"
    USV_DETECTED = "usv_detected"
    USV_LOST = "usv_lost"
    USV_REACQUIRED = "usv_reacquired"
    RECOVERY_FAILED = "recovery_failed"
    LIDAR_ACQUIRED = "lidar_acquired"
    REVISIT_DUE = "revisit_due"
    REVISIT_DONE = "revisit_done"
    HANDOFF_COMPLETE = "handoff_complete"
    MANUAL = "manual"
    RESUME = "resume"
    TARGET_DESIGNATED = "target_designated"


_T = Trigger
#: mode -> trigger -> next mode.  The one initial mode is IDLE; DONE and ABORTED are terminal.
TRANSITIONS: dict[Mode, dict[Trigger, Mode]] = {
    Mode.IDLE: {_T.START: Mode.SEARCH, _T.ABORT: Mode.ABORTED},
    Mode.SEARCH: {_T.TARGET_DETECTED: Mode.TRACK_TARGET, _T.PLAN_COMPLETE: Mode.SEARCH, _T.ABORT: Mode.ABORTED,
                  _T.TARGET_DESIGNATED: Mode.TRACK_TARGET},
    Mode.TRACK_TARGET: {_T.TARGET_RANGED: Mode.CONFIRM, _T.TARGET_LOST: Mode.SEARCH, _T.ABORT: Mode.ABORTED,
                        _T.TARGET_DESIGNATED: Mode.TRACK_TARGET},
    Mode.CONFIRM: {_T.TARGET_CONFIRMED: Mode.ACQUIRE_USV, _T.TARGET_LOST: Mode.SEARCH, _T.ABORT: Mode.ABORTED,
                   _T.TARGET_DESIGNATED: Mode.TRACK_TARGET},
    Mode.ACQUIRE_USV: {_T.USV_DETECTED: Mode.GUIDE, _T.ABORT: Mode.ABORTED},
    Mode.GUIDE: {_T.USV_LOST: Mode.RECOVER_USV, _T.LIDAR_ACQUIRED: Mode.HANDOFF, _T.REVISIT_DUE: Mode.REVISIT_TARGET,
                 _T.ABORT: Mode.ABORTED},
    # the pod leaves the USV for the target and comes back; the USV is steered on predictions
    Mode.REVISIT_TARGET: {_T.REVISIT_DONE: Mode.GUIDE, _T.USV_LOST: Mode.RECOVER_USV,
                          _T.LIDAR_ACQUIRED: Mode.HANDOFF, _T.TARGET_LOST: Mode.SEARCH, _T.ABORT: Mode.ABORTED},
    Mode.RECOVER_USV: {_T.USV_REACQUIRED: Mode.GUIDE, _T.RECOVERY_FAILED: Mode.ACQUIRE_USV,
                       _T.LIDAR_ACQUIRED: Mode.HANDOFF, _T.ABORT: Mode.ABORTED},
    Mode.HANDOFF: {_T.HANDOFF_COMPLETE: Mode.DONE, _T.ABORT: Mode.ABORTED},
    # the operator steers the pod; RESUME goes back to the mode MANUAL was entered from
    # (RESUMABLE_MODES: a history transition, so it is not a row of this table)
    Mode.MANUAL: {_T.TARGET_DESIGNATED: Mode.TRACK_TARGET, _T.ABORT: Mode.ABORTED},
    Mode.DONE: {},
    Mode.ABORTED: {},
}
INITIAL_MODE = Mode.IDLE
TERMINAL_MODES = frozenset({Mode.DONE, Mode.ABORTED})
#: the modes the operator can take the pod from (MANUAL) and that RESUME returns to: every mode
#: of a mission in flight (not IDLE, which lasts until the first frame, nor a terminal one)
RESUMABLE_MODES = frozenset(m for m in Mode if m not in TERMINAL_MODES and m not in (Mode.IDLE, Mode.MANUAL))
for _m in RESUMABLE_MODES:
    TRANSITIONS[_m][_T.MANUAL] = Mode.MANUAL
#: the modes in which the operator may designate the target (-> TRACK_TARGET on the designated vessel)
TARGET_DESIGNATION_MODES = frozenset({Mode.SEARCH, Mode.TRACK_TARGET, Mode.CONFIRM, Mode.MANUAL})
#: the modes in which the operator may designate the USV (the pod aligns on the designated vessel)
USV_DESIGNATION_MODES = frozenset({Mode.ACQUIRE_USV, Mode.GUIDE, Mode.RECOVER_USV})

#: one colour per mode (CSS hex), for the console's mode badge and timeline and the plots
MODE_COLOURS: dict[Mode, str] = {
    Mode.IDLE: "#5b6775", Mode.SEARCH: "#1f6feb", Mode.TRACK_TARGET: "#8250df", Mode.CONFIRM: "#6f42c1",
    Mode.ACQUIRE_USV: "#bf8700", Mode.GUIDE: "#2e7d32", Mode.REVISIT_TARGET: "#5e35b1", Mode.RECOVER_USV: "#d9480f",
    Mode.HANDOFF: "#00838f", Mode.MANUAL: "#c2185b",
    Mode.DONE: "#1b5e20", Mode.ABORTED: "#b71c1c",
}

#: each mode in plain words for an operator (label, what the system is doing); the console
#: shows the label, with the mode's name in its tooltip
MODE_LABELS: dict[Mode, tuple[str, str]] = {
    Mode.IDLE: ("Idle", "no mission running"),
    Mode.SEARCH: ("Searching", "the pod sweeps the search rings for the target"),
    Mode.TRACK_TARGET: ("Tracking target", "the pod centres a target detection and ranges it with the laser"),
    Mode.CONFIRM: ("Confirming target", "laser-ranged fixes of the target until its position is sure"),
    Mode.ACQUIRE_USV: ("Finding the USV", "the pod looks for the USV where its datalink range puts it"),
    Mode.GUIDE: ("Guiding the USV", "the USV is steered to meet the target; the pod follows the USV"),
    Mode.REVISIT_TARGET: ("Re-checking target", "the pod leaves the USV briefly to fix the moving target again"),
    Mode.RECOVER_USV: ("Recovering the USV", "the USV was lost from view: the pod widens its view and spirals"),
    Mode.HANDOFF: ("Handing off", "the USV's own LiDAR has the target; the handoff is being held"),
    Mode.MANUAL: ("Manual pod control", "the operator steers the pod; the estimators keep running"),
    Mode.DONE: ("Done", "the USV has the target: mission complete"),
    Mode.ABORTED: ("Aborted", "the operator aborted the mission"),
}


class OperatorKind(StrEnum):
    """What the operator can ask of a run."""

    START = "start"
    ABORT = "abort"
    RECOVERY_TEST = "recovery_test"
    DESIGNATE = "designate"
    POD = "pod"
    RESUME = "resume"


@dataclass(frozen=True)
class OperatorCommand:
    """An operator input: ``start``, ``abort``, ``recovery_test`` (with ``duration_s``, s),
    ``designate``, ``pod`` or ``resume``.

    ``designate``: ``identity`` (``target`` or ``usv``), the designated box's centre as a unit
    line of sight in L (``line_of_sight``, from the pose of the frame the operator drew it on)
    and its angular radius (``radius_rad``).  ``pod`` (manual pod control): rates
    (``pitch_rate_rad_s`` positive down, ``yaw_rate_rad_s`` positive left, ``hfov_rate_rad_s``
    positive wider), and/or absolute targets (``pitch_rad``, ``yaw_rad`` relative to the body,
    ``hfov_rad``; None: keep).  ``reason``: the operator's words for the event.
    ``kind`` may be given as an :class:`OperatorKind` or its string value.
    """

    kind: OperatorKind
    duration_s: float = 0.0
    identity: str | None = None
    line_of_sight: tuple[float, float, float] | None = None
    radius_rad: float = 0.0
    pitch_rate_rad_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    hfov_rate_rad_s: float = 0.0
    pitch_rad: float | None = None
    yaw_rad: float | None = None
    hfov_rad: float | None = None
    reason: str = ""

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", OperatorKind(self.kind))
        except ValueError:
            raise ValueError(f"kind: must be one of {', '.join(k.value for k in OperatorKind)}, "
                             f"got {self.kind!r}") from None
        if self.kind is OperatorKind.RECOVERY_TEST and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s: must be > 0 for a recovery test, got {self.duration_s!r}")
        if self.kind is OperatorKind.DESIGNATE:
            if self.identity not in ("target", "usv"):
                raise ValueError(f"identity: must be target or usv, got {self.identity!r}")
            los = self.line_of_sight
            if los is None or len(los) != 3 or not all(math.isfinite(x) for x in los) or not (
                    abs(math.sqrt(sum(x * x for x in los)) - 1.0) < 1e-6):
                raise ValueError(f"line_of_sight: must be a unit vector, got {los!r}")
            if not (math.isfinite(self.radius_rad) and 0 < self.radius_rad < math.pi / 2):
                raise ValueError(f"radius_rad: must be in (0, pi/2), got {self.radius_rad!r}")
        if self.kind is OperatorKind.POD:
            for name in ("pitch_rate_rad_s", "yaw_rate_rad_s", "hfov_rate_rad_s", "pitch_rad", "yaw_rad", "hfov_rad"):
                x = getattr(self, name)
                if x is not None and not math.isfinite(x):
                    raise ValueError(f"{name}: must be finite, got {x!r}")
            if self.hfov_rad is not None and not self.hfov_rad > 0:
                raise ValueError(f"hfov_rad: must be > 0, got {self.hfov_rad!r}")


__all__ = ["INITIAL_MODE", "MODE_COLOURS", "RESUMABLE_MODES", "TARGET_DESIGNATION_MODES", "TERMINAL_MODES",
           "TRANSITIONS", "USV_DESIGNATION_MODES", "Mode", "OperatorCommand", "OperatorKind", "Trigger"]
