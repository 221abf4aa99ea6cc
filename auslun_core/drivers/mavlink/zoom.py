"""Zoom a camera to a horizontal FOV over MAV_CMD_SET_CAMERA_ZOOM, whatever zoom types it accepts,
and say which HFOV its frames have.

Pure code: no sockets, threads or clock; every time comes in as an argument (``t_s``, seconds on
any one monotonic clock).  Angles are radians inside; degrees only in ``lenses.json``, in the
records of :func:`lens_from_dict` (``*_deg``) and in the MAVLink-facing HFOV value of a
ZOOM_TYPE_HORIZONTAL_FOV command.

Method order
------------
MAV_CMD_SET_CAMERA_ZOOM takes param1 = zoom type, param2 = value.  :class:`ZoomController` tries

1. ``"hfov"``: ZOOM_TYPE_HORIZONTAL_FOV (4), value in degrees.  The camera does the optics; its
   CAMERA_FOV_STATUS ``hfov`` is the feedback and the frames' HFOV.
2. ``"range"``: ZOOM_TYPE_RANGE (2), value 0..100 % of the zoom range, through a
   :class:`LensModel`; the feedback is CAMERA_SETTINGS ``zoomLevel`` (the same percent scale, NaN
   when unknown).
3. ``"continuous"``: ZOOM_TYPE_CONTINUOUS (1), timed pulses of +1 (in) / -1 (out) ended by 0
   (stop), with the same ``zoomLevel`` feedback.

The COMMAND_ACK of each command decides: ACCEPTED confirms the method; DENIED, UNSUPPORTED or
FAILED moves to the next one (the refused types are remembered; a type that was once accepted is
refused only after three such answers in a row, as a FAILED can be transient); no ACK after three
sends counts as a refusal.  ArduPilot's AP_Camera answers DENIED to every type but CONTINUOUS and
RANGE (``AP_Camera::handle_mav_SET_CAMERA_ZOOM``), and MAVSDK's camera server denies
HORIZONTAL_FOV too, so on those the controller ends up in ``"range"``.

Formulas
--------
Pinhole lens of wide (1x) HFOV ``H_w`` and zoom multiplier ``z`` in [1, z_max]::

    z = tan(H_w / 2) / tan(H / 2)          H = 2 atan(tan(H_w / 2) / z)

and ArduPilot's RANGE mapping (``AP_Mount_Siyi::set_zoom``, and the reverse for the
``zoomLevel`` it reports in ``send_camera_settings``)::

    z = 1 + (z_max - 1) * percent / 100    percent = 100 (z - 1) / (z_max - 1)

A measured table of (zoom, HFOV) pairs replaces the pinhole model: it is interpolated piecewise
linearly in (ln z, ln tan(H / 2)), which is monotone and exact for a pinhole lens (there
``ln tan(H / 2) = ln tan(H_w / 2) - ln z``).

The loop
--------
A feedback round is one command, a settle time (``settle_s``), and the first ``zoomLevel`` after it
that has stopped changing (two samples within ``still_tol_pct`` and ``still_rate_pct_s``), so a
camera that lags or slews slowly closes its round only once it is there.  At most one new command
per round.  A round settles when the HFOV of the reported level is within ``tol_rad`` (default
0.5 deg) of the target (clamped to the lens's range), plus what the camera cannot resolve (below).

``"range"`` works in log-zoom ``u = ln z``.  The camera's map from commanded to reported log-zoom
is known at two anchors (0 % is 1x, 100 % is z_max) and at every settled round, of any target;
the next command inverts a monotone cubic through those points at the target's log-zoom.  With
no rounds yet that is the model (the identity map); each round adds a point, so the command
integrates the observed error and a camera whose percent -> zoom mapping is not the model's still
converges, and what was learnt near one zoom starts the next target there (a level that did not
move is a flat of the map: the next command goes beyond it).  A camera with a multiplier
resolution (``LensModel.zoom_step``: ArduPilot sends SIYI cameras integer and tenths, the fraction
truncated) is aimed at the step whose HFOV is nearest the target, sent the percent of that step
plus a quarter step, and settles within ``tol_rad`` of that step's HFOV.

``"continuous"``: each round is a pulse towards the target of ``|u* - u_obs| / rate`` seconds
(bounded by ``min_pulse_s`` / ``max_pulse_s``), then stop (0).  The rate (d ln z / dt) starts at
``ln z_max / continuous_sweep_s`` and is re-learnt from each pulse long enough to measure.  The
first command is a stop: it probes the type and gets a fresh ``zoomLevel``.  Tolerance: plus half
a reported step and half the move of the shortest pulse.

Stale zoomLevel.  ArduPilot's SIYI driver (``AP_Mount_Siyi::process_packet``) updates the
multiplier it reports only from the camera's reply to a manual (continuous) zoom command, not after
an absolute one, so after a RANGE command ``zoomLevel`` can stay at its old value.  When a round's
level has not moved at all although the command asked for a clear change, the controller sends
one CONTINUOUS 0 (stop; it makes the SIYI camera answer with its multiplier).  If the level then
moves, every later RANGE command is followed by that stop; if it does not, the reading stands
(the camera really did not move).  After ``frozen_after_rounds`` such rounds in a row (or with
CONTINUOUS refused) the controller runs open loop (:attr:`ZoomController.open_loop`): it sends
the model's command, the HFOV estimate is the model's for the command and
:attr:`ZoomController.settled` stays False, until the level moves again.

Why ArduPilot's CAMERA_FOV_STATUS hfov is not used in "range" / "continuous"
---------------------------------------------------------------------------------------
``AP_Camera_Backend::send_camera_fov_status`` fills ``hfov``/``vfov`` from
``horizontal_fov()``/``vertical_fov()``, which are the fixed parameters CAMx_HFOV / CAMx_VFOV
(``AP_Camera_Backend.h``): they do not follow the zoom.  So the frames' HFOV
(:attr:`ZoomController.hfov_estimate_rad`) is the lens model at the last reported ``zoomLevel`` in
those modes; CAMERA_FOV_STATUS is believed only from a camera that accepted
ZOOM_TYPE_HORIZONTAL_FOV.  Before any feedback the estimate is the commanded value (or the wide
HFOV).  The model itself cannot be checked through ``zoomLevel``: a lens whose real wide HFOV is
3 % off its record settles on the record and its frames are 3 % off; a measured table fixes that.

What the caller does: send each :meth:`ZoomController.next_command` as MAV_CMD_SET_CAMERA_ZOOM
(param1 = type, param2 = value), pass the COMMAND_ACK of MAV_CMD_SET_CAMERA_ZOOM to
:meth:`~ZoomController.on_ack` with the type it answered (:attr:`~ZoomController.awaiting_ack`),
CAMERA_SETTINGS ``zoomLevel`` to :meth:`~ZoomController.on_zoom_level` and CAMERA_FOV_STATUS
``hfov`` (converted to radians) to :meth:`~ZoomController.on_fov_status`, and call
``next_command`` often (the continuous pulses end at the first call after their planned stop).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

from auslun_core.drivers.mavlink.link import mavlink
from auslun_core.lens import LensModel, finite_number, pchip_interp

logger = logging.getLogger(__name__)

# MAVLink CAMERA_ZOOM_TYPE and MAV_RESULT values, from pymavlink's dialect
ZOOM_TYPE_STEP = mavlink.ZOOM_TYPE_STEP
ZOOM_TYPE_CONTINUOUS = mavlink.ZOOM_TYPE_CONTINUOUS
ZOOM_TYPE_RANGE = mavlink.ZOOM_TYPE_RANGE
ZOOM_TYPE_FOCAL_LENGTH = mavlink.ZOOM_TYPE_FOCAL_LENGTH
ZOOM_TYPE_HORIZONTAL_FOV = mavlink.ZOOM_TYPE_HORIZONTAL_FOV
MAV_RESULT_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
MAV_RESULT_TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
MAV_RESULT_DENIED = mavlink.MAV_RESULT_DENIED
MAV_RESULT_UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
MAV_RESULT_FAILED = mavlink.MAV_RESULT_FAILED
MAV_RESULT_IN_PROGRESS = mavlink.MAV_RESULT_IN_PROGRESS

#: the answers that refuse a zoom type
REFUSALS = frozenset({MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED})

METHOD_HFOV = "hfov"
METHOD_RANGE = "range"
METHOD_CONTINUOUS = "continuous"
#: the methods in the order they are tried, and the zoom type each one sends
METHODS = (METHOD_HFOV, METHOD_RANGE, METHOD_CONTINUOUS)
METHOD_ZOOM_TYPE = {METHOD_HFOV: ZOOM_TYPE_HORIZONTAL_FOV, METHOD_RANGE: ZOOM_TYPE_RANGE,
                    METHOD_CONTINUOUS: ZOOM_TYPE_CONTINUOUS}

class ZoomCommand(NamedTuple):
    """One MAV_CMD_SET_CAMERA_ZOOM: param1 = ``zoom_type``, param2 = ``value`` (degrees for
    ZOOM_TYPE_HORIZONTAL_FOV, percent for ZOOM_TYPE_RANGE, -1 / 0 / +1 for ZOOM_TYPE_CONTINUOUS)."""

    zoom_type: int
    value: float


@dataclass(frozen=True)
class ZoomControllerParams:
    """Settings of :class:`ZoomController` (times in seconds of the caller's clock).

    Attributes:
        tol_rad: settled when the HFOV is within this of the target (0.5 deg).
        settle_s: a round's feedback counts only this long after its command (or stop-poll).
        still_tol_pct, still_rate_pct_s: the zoom has stopped when two consecutive ``zoomLevel``
            samples differ by at most this (percent) and at most this per second.
        resend_s: an unacknowledged command is re-sent after this; an HFOV command is also
            re-sent at this period until settled.
        max_sends_unacked: a zoom type counts as refused after this many sends without any ACK.
        failures_before_refusing: a type once ACCEPTED is refused after this many refusals in a row.
        feedback_timeout_s: a round without closing feedback this long after its command makes the
            controller open loop (until feedback returns).
        max_rounds: the rounds spent on one target before giving up on it (logged).
        continuous_sweep_s: initial guess of the time the continuous zoom takes over the whole range.
        min_pulse_s, max_pulse_s: bounds of a continuous pulse.
        poll_stale_with_stop: on a stale ``zoomLevel`` in "range", send CONTINUOUS 0 to refresh it.
        frozen_after_rounds: rounds in a row whose (refreshed) ``zoomLevel`` did not move although
            the command asked for a clear change, after which "range" is open loop.
        hfov_default_rad: the HFOV estimate with neither lens nor feedback.
    """

    tol_rad: float = math.radians(0.5)
    settle_s: float = 0.5
    still_tol_pct: float = 0.05
    still_rate_pct_s: float = 0.2
    resend_s: float = 1.0
    max_sends_unacked: int = 3
    failures_before_refusing: int = 3
    feedback_timeout_s: float = 5.0
    max_rounds: int = 10
    continuous_sweep_s: float = 5.0
    min_pulse_s: float = 0.05
    max_pulse_s: float = 10.0
    poll_stale_with_stop: bool = True
    frozen_after_rounds: int = 2
    hfov_default_rad: float = math.radians(60.0)

    def __post_init__(self) -> None:
        for name in ("tol_rad", "settle_s", "still_tol_pct", "still_rate_pct_s", "resend_s", "feedback_timeout_s",
                     "continuous_sweep_s", "min_pulse_s", "max_pulse_s", "hfov_default_rad"):
            v = getattr(self, name)
            if not (finite_number(v) and v > 0):
                raise ValueError(f"ZoomControllerParams.{name}: must be a finite number > 0, got {v!r}")
        for name in ("max_sends_unacked", "failures_before_refusing", "max_rounds", "frozen_after_rounds"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"ZoomControllerParams.{name}: must be an integer >= 1, got {v!r}")
        if self.min_pulse_s > self.max_pulse_s:
            raise ValueError(f"ZoomControllerParams.min_pulse_s: must not exceed max_pulse_s, got {self.min_pulse_s!r}")


@dataclass
class _Round:
    """One command and the feedback that closes it."""

    t_cmd: float
    p_before: float | None  # the reported level before the command (percent)
    u_cmd: float = 0.0  # range: the commanded log-zoom
    p_cmd: float = 0.0  # range: the commanded percent
    poll_t: float | None = None  # when the CONTINUOUS 0 that refreshes zoomLevel went out
    need_poll: bool = False
    closed: bool = False
    # continuous
    phase: str = "idle"  # continuous: probe | queued | pulse | settling
    direction: int = 0
    pulse_s: float = 0.0
    t_stop_plan: float = math.inf
    t_stop: float | None = None
    u_before: float | None = None


class ZoomController:
    """Command the zoom by the best method the camera accepts and estimate the frames' HFOV.

    ``lens`` is needed for "range" and "continuous" (without it only "hfov" is tried);
    ``methods`` restricts and orders the methods (default :data:`METHODS`).
    """

    #: settled (command, observation) points kept for the range map
    MEMORY_LEN = 32

    def __init__(self, lens: LensModel | None, params: ZoomControllerParams | None = None,
                 methods: Iterable[str] = METHODS) -> None:
        self.lens = lens
        self.params = params if params is not None else ZoomControllerParams()
        ms = tuple(dict.fromkeys(methods))
        for m in ms:
            if m not in METHODS:
                raise ValueError(f"methods: unknown method {m!r} (known: {', '.join(METHODS)})")
        if lens is None and any(m != METHOD_HFOV for m in ms):
            logger.info("zoom: no lens model, so only the 'hfov' method can be used")
            ms = tuple(m for m in ms if m == METHOD_HFOV)
        self._methods = ms
        self._refused: set[int] = set()
        self._accepted: set[int] = set()
        self._refusals_in_row: dict[int, int] = {}
        self._unacked_sends: dict[int, int] = {}
        self._awaiting: int | None = None  # type of the last command, until its ACK
        self._last_sent: ZoomCommand | None = None
        self._last_sent_t = -math.inf
        self._retry_at = math.inf  # TEMPORARILY_REJECTED etc.: re-send at this time
        self._target_raw: float | None = None
        self._target: float | None = None
        self._dirty = False  # a first command for the target (or a new method) is due
        self._levels: deque[tuple[float, float]] = deque(maxlen=64)  # (t, percent) of zoomLevel
        self._fov: tuple[float, float] | None = None  # (t, hfov_rad) of CAMERA_FOV_STATUS
        self._round: _Round | None = None
        self._queued: ZoomCommand | None = None  # the correction a closed round asked for
        self._rounds = 0
        self._rounds_to_settle: int | None = None
        self._settled = False
        self._gave_up = False
        self._memory: list[tuple[float, float]] = []  # settled (u_cmd, u_obs) of every target, monotone
        self._last_range_cmd: tuple[float, float] | None = None  # (t, percent)
        self._poll_mode = False  # zoomLevel refreshes only after a CONTINUOUS 0
        self._frozen = False  # zoomLevel does not follow RANGE at all
        self._unmoved_rounds = 0
        self._no_feedback = False  # no zoomLevel at all for feedback_timeout_s while a round waits
        self._last_level_t = -math.inf
        self._rate = (math.log(lens.zoom_max) / self.params.continuous_sweep_s
                      if lens is not None and lens.zoom_max > 1.0 else 0.1)
        self._method_seen: str | None = None

    # ------------------------------------------------------------------ state

    @property
    def method(self) -> str | None:
        """The method in use: the first of the order whose zoom type was not refused (None: none left)."""
        for m in self._methods:
            if METHOD_ZOOM_TYPE[m] not in self._refused:
                return m
        return None

    @property
    def method_confirmed(self) -> bool:
        """The camera has ACCEPTED the current method's zoom type."""
        m = self.method
        return m is not None and METHOD_ZOOM_TYPE[m] in self._accepted

    @property
    def refused(self) -> frozenset[int]:
        """The zoom types the camera refused."""
        return frozenset(self._refused)

    def answers(self) -> dict[str, list[int]]:
        """The zoom types the camera has accepted and refused so far (what a replay of a later run
        needs to start where this controller stood, :meth:`assume_answers`)."""
        return {"accepted": sorted(self._accepted), "refused": sorted(self._refused)}

    def assume_answers(self, accepted: Iterable[int], refused: Iterable[int]) -> None:
        """Start from these answers of the camera (:meth:`answers` of the controller of an earlier
        run on the same link), as if they had come; the range map learnt then is not carried."""
        before = self.method
        self._refused = {int(t) for t in refused}
        self._accepted = {int(t) for t in accepted} - self._refused
        if self.method != before:
            self._method_changed()

    @property
    def awaiting_ack(self) -> int | None:
        """The zoom type of the last command sent, until its COMMAND_ACK arrives."""
        return self._awaiting

    @property
    def target_hfov_rad(self) -> float | None:
        """The target in use (clamped to the lens's range when there is a lens)."""
        return self._target

    @property
    def rounds(self) -> int:
        """Feedback rounds closed for the current target."""
        return self._rounds

    @property
    def rounds_to_settle(self) -> int | None:
        """The round at which the current target first settled (None: not yet)."""
        return self._rounds_to_settle

    @property
    def open_loop(self) -> bool:
        """No usable zoom feedback: the estimate is the model of the command."""
        return self._frozen or self._no_feedback

    @property
    def zoom_rate_log_per_s(self) -> float:
        """The continuous zoom rate (d ln z / dt) learnt so far."""
        return self._rate

    @property
    def settled(self) -> bool:
        """The zoom feedback says the target is reached (within ``tol_rad``, or the best step)."""
        return self._settled and self._target is not None and not self.open_loop

    @property
    def hfov_estimate_rad(self) -> float:
        """The HFOV to use for frames now.

        "hfov" (accepted): the camera's last CAMERA_FOV_STATUS.  "range" / "continuous": the lens
        model at the last reported zoomLevel (not a level known to be stale).  Before any such
        feedback: the commanded value (HFOV target, or the model of the commanded percent), else
        the wide HFOV (or ``hfov_default_rad`` without a lens).
        """
        m, lens = self.method, self.lens
        if m == METHOD_HFOV:
            if self.method_confirmed and self._fov is not None:
                return self._fov[1]
            if self._last_sent is not None and self._last_sent.zoom_type == ZOOM_TYPE_HORIZONTAL_FOV:
                return math.radians(self._last_sent.value)
        elif lens is not None and m is not None:
            p = self._usable_level()
            if p is not None:
                return lens.hfov_for_percent(p)
            if m == METHOD_RANGE and self._last_range_cmd is not None:
                return lens.hfov_for_percent(self._last_range_cmd[1])
        return lens.hfov_wide_rad if lens is not None else self.params.hfov_default_rad

    # ------------------------------------------------------------------ inputs

    def set_target(self, hfov_rad: float) -> None:
        """Zoom to ``hfov_rad`` (a repeat of the current target changes nothing)."""
        if not (finite_number(hfov_rad) and 0.0 < hfov_rad < math.pi):
            raise ValueError(f"hfov_rad: must be in (0, pi), got {hfov_rad!r}")
        if self._target_raw is not None and abs(hfov_rad - self._target_raw) <= 1e-9:
            return
        self._target_raw = hfov_rad
        tgt = self.lens.clamp_hfov(hfov_rad) if self.lens is not None else hfov_rad
        if tgt != hfov_rad:
            logger.info("zoom: target %.2f deg is outside the lens's %.2f..%.2f deg: using %.2f deg",
                        math.degrees(hfov_rad), math.degrees(self.lens.hfov_narrow_rad if self.lens else 0.0),
                        math.degrees(self.lens.hfov_wide_rad if self.lens else 0.0), math.degrees(tgt))
        self._target = tgt
        self._new_target_state()

    def on_ack(self, zoom_type: int, result: int) -> None:
        """The COMMAND_ACK of a MAV_CMD_SET_CAMERA_ZOOM of type ``zoom_type``."""
        if self._awaiting == zoom_type:
            self._awaiting = None
        self._unacked_sends[zoom_type] = 0
        before = self.method
        if result in (MAV_RESULT_ACCEPTED, MAV_RESULT_IN_PROGRESS):
            if zoom_type not in self._accepted:
                logger.info("zoom: the camera accepts zoom type %d", zoom_type)
            self._accepted.add(zoom_type)
            self._refusals_in_row[zoom_type] = 0
            self._retry_at = math.inf
        elif result in REFUSALS:
            n = self._refusals_in_row.get(zoom_type, 0) + 1
            self._refusals_in_row[zoom_type] = n
            if zoom_type not in self._accepted or n >= self.params.failures_before_refusing:
                self._refuse(zoom_type, f"answered {result}")
            else:
                logger.warning("zoom: type %d answered %d after being accepted (%d in a row): retrying",
                               zoom_type, result, n)
                self._retry_at = self._last_sent_t + self.params.resend_s
        else:
            logger.warning("zoom: type %d answered %d: re-sending later", zoom_type, result)
            self._retry_at = self._last_sent_t + self.params.resend_s
        if self.method != before:
            self._method_changed()

    def on_zoom_level(self, percent: float, t_s: float) -> None:
        """CAMERA_SETTINGS ``zoomLevel`` (percent of the zoom range, NaN when unknown) at ``t_s``."""
        if not finite_number(percent):
            return
        level = min(max(float(percent), 0.0), 100.0)
        if self._frozen and self._levels and abs(level - self._levels[-1][1]) > 1e-6:
            logger.info("zoom: zoomLevel moves again: closing the loop")
            self._frozen = False
            self._unmoved_rounds = 0
            self._dirty = self._target is not None
        self._levels.append((t_s, level))
        self._last_level_t = t_s
        if self._no_feedback:
            logger.info("zoom: zoomLevel arrives again")
            self._no_feedback = False
        m = self.method
        if m == METHOD_RANGE:
            self._range_feedback(t_s)
        elif m == METHOD_CONTINUOUS:
            self._continuous_feedback(t_s)

    def on_fov_status(self, hfov_rad: float, t_s: float) -> None:
        """CAMERA_FOV_STATUS ``hfov`` (converted to radians) at ``t_s``; believed only in "hfov" mode
        from a camera that ACCEPTED ZOOM_TYPE_HORIZONTAL_FOV."""
        if not (finite_number(hfov_rad) and 0.0 < hfov_rad < math.pi):
            return
        if self.method != METHOD_HFOV or not self.method_confirmed:
            return
        self._fov = (t_s, hfov_rad)
        r = self._round
        if self._target is not None and r is not None and t_s >= r.t_cmd:
            if abs(hfov_rad - self._target) <= self.params.tol_rad:
                self._mark_settled()
            else:
                self._settled = False

    # ------------------------------------------------------------------ output

    def next_command(self, t_s: float) -> ZoomCommand | None:
        """The MAV_CMD_SET_CAMERA_ZOOM to send at ``t_s``, or None."""
        m = self.method
        if m != self._method_seen:
            self._method_seen = m
            if m is not None and self._target is not None:
                self._dirty = True
        if m is None or self._target is None or self.lens is None and m != METHOD_HFOV:
            return None
        p = self.params
        if self._awaiting is not None and not (m == METHOD_CONTINUOUS and self._stop_due(t_s)):
            # one zoom command in flight at a time (a COMMAND_ACK does not say which zoom type it answers)
            if self._last_sent is None or t_s - self._last_sent_t < p.resend_s:
                return None
            n = self._unacked_sends.get(self._awaiting, 0)
            if n >= p.max_sends_unacked:
                self._refuse(self._awaiting, f"no COMMAND_ACK after {n} sends")
                if self.method != m:
                    self._method_changed()
                return self.next_command(t_s)
            return self._send(self._last_sent, t_s)  # re-send the unacknowledged command
        if self._retry_at <= t_s and self._last_sent is not None:
            self._retry_at = math.inf
            return self._send(self._last_sent, t_s)
        if m == METHOD_HFOV:
            return self._hfov_next(t_s)
        self._check_feedback(t_s)
        if m == METHOD_RANGE:
            return self._range_next(t_s)
        return self._continuous_next(t_s)

    def _check_feedback(self, t_s: float) -> None:
        """Open loop while a round has waited ``feedback_timeout_s`` without any zoomLevel."""
        r = self._round
        if self._no_feedback or r is None or r.closed or r.phase in ("queued", "pulse"):
            return
        if t_s - max(self._last_level_t, r.t_cmd) >= self.params.feedback_timeout_s:
            self._no_feedback = True
            logger.warning("zoom: no zoomLevel (CAMERA_SETTINGS) for %.1f s: open loop (HFOV from the model of the "
                           "command)", self.params.feedback_timeout_s)

    # ------------------------------------------------------------------ common internals

    def _send(self, cmd: ZoomCommand, t_s: float) -> ZoomCommand:
        self._last_sent, self._last_sent_t = cmd, t_s
        self._awaiting = cmd.zoom_type
        self._unacked_sends[cmd.zoom_type] = self._unacked_sends.get(cmd.zoom_type, 0) + 1
        return cmd

    def _refuse(self, zoom_type: int, why: str) -> None:
        if zoom_type not in self._refused:  # expected while probing (ArduPilot denies HORIZONTAL_FOV)
            logger.info("zoom: zoom type %d refused (%s)", zoom_type, why)
        self._refused.add(zoom_type)
        self._accepted.discard(zoom_type)
        if self._awaiting == zoom_type:
            self._awaiting = None
        if zoom_type == ZOOM_TYPE_CONTINUOUS and self._poll_mode:
            logger.warning("zoom: CONTINUOUS refused, zoomLevel cannot be refreshed after RANGE: open loop")
            self._frozen = True

    def _method_changed(self) -> None:
        m = self.method
        logger.info("zoom: method now %s", m)
        self._method_seen = m
        self._fov = None  # believed only from a camera in "hfov" mode
        self._round = None
        self._queued = None
        self._settled = False
        self._rounds = 0
        self._rounds_to_settle = None
        self._gave_up = False
        self._retry_at = math.inf
        self._dirty = m is not None and self._target is not None
        if m is None:
            logger.error("zoom: the camera refused every zoom method tried (%s)", ", ".join(self._methods))

    def _new_target_state(self) -> None:
        self._dirty = True
        self._queued = None
        self._settled = False
        self._rounds = 0
        self._rounds_to_settle = None
        self._gave_up = False
        if self._round is not None and self._round.phase == "pulse":
            return  # a running pulse still ends with its stop
        self._round = None

    def _mark_settled(self) -> None:
        if not self._settled:
            self._settled = True
            if self._rounds_to_settle is None:
                self._rounds_to_settle = max(self._rounds, 1)
                logger.debug("zoom: settled at %.2f deg in %d round(s) (%s)",
                             math.degrees(self.hfov_estimate_rad), self._rounds_to_settle, self.method)

    def _level_before(self, t_s: float) -> float | None:
        for t, p in reversed(self._levels):
            if t <= t_s:
                return p
        return None

    def _still_level(self, t_from: float) -> float | None:
        """The last level if it has stopped moving (its last two samples after ``t_from``)."""
        if len(self._levels) < 2:
            return None
        (t0, p0), (t1, p1) = self._levels[-2], self._levels[-1]
        if t0 < t_from or t1 <= t0:
            return None
        dp = abs(p1 - p0)
        if dp <= self.params.still_tol_pct and dp / (t1 - t0) <= self.params.still_rate_pct_s:
            return p1
        return None

    def _usable_level(self) -> float | None:
        """The last reported level, unless it is known not to follow the RANGE commands."""
        if not self._levels:
            return None
        t_last, p_last = self._levels[-1]
        if self.method == METHOD_RANGE and self._last_range_cmd is not None:
            if self._frozen or (self._no_feedback and self._last_range_cmd[0] > t_last):
                return None
            if self._poll_mode:
                r = self._round
                t_cmd = self._last_range_cmd[0]
                if r is None or r.poll_t is None or r.poll_t < t_cmd or t_last < r.poll_t:
                    return None  # not refreshed since the last RANGE command
        return p_last

    def _tol_for(self, target: float) -> float:
        """Tolerance on the HFOV: ``tol_rad`` plus what the camera cannot resolve.

        "range": the error of the best multiplier step (the camera sits on a step).
        "continuous": half a reported step (the camera is between steps, the report rounds) and
        half the move of the shortest pulse.
        """
        lens, tol = self.lens, self.params.tol_rad
        if lens is None:
            return tol
        z = lens.zoom_for_hfov(target)
        if self.method == METHOD_CONTINUOUS:
            dh_du = abs(lens.hfov_for_zoom(min(z * 1.01, lens.zoom_max)) - lens.hfov_for_zoom(z / 1.01)) / (
                2.0 * math.log(1.01))
            extra = dh_du * 0.5 * self._rate * self.params.min_pulse_s
            if lens.zoom_step > 0.0:
                extra += 0.5 * abs(lens.hfov_for_zoom(z) - lens.hfov_for_zoom(z + lens.zoom_step))
            return tol + extra
        if lens.zoom_step <= 0.0:
            return tol
        return tol + abs(lens.hfov_for_zoom(self._goal_zoom(target)) - target)

    def _round_budget_left(self) -> bool:
        if self._rounds >= self.params.max_rounds:
            if not self._gave_up:
                self._gave_up = True
                logger.warning("zoom: %d rounds without reaching %.2f deg (%s): giving up on this target",
                               self._rounds, math.degrees(self._target or 0.0), self.method)
            return False
        return True

    # ------------------------------------------------------------------ hfov

    def _hfov_next(self, t_s: float) -> ZoomCommand | None:
        assert self._target is not None
        cmd = ZoomCommand(ZOOM_TYPE_HORIZONTAL_FOV, math.degrees(self._target))
        if self._dirty:
            self._dirty = False
            self._round = _Round(t_cmd=t_s, p_before=None)
            self._rounds += 1
            return self._send(cmd, t_s)
        if not self._settled and t_s - self._last_sent_t >= self.params.resend_s and self._round_budget_left():
            self._rounds += 1
            return self._send(cmd, t_s)
        return None

    # ------------------------------------------------------------------ range

    def _range_command(self, u: float) -> tuple[ZoomCommand, float]:
        """The RANGE command for log-zoom ``u`` (snapped to the multiplier step) and its log-zoom."""
        lens = self.lens
        assert lens is not None
        z = min(max(math.exp(u), 1.0), lens.zoom_max)
        if lens.zoom_step > 0.0:  # the nearest step, plus a quarter step against truncation
            z = min(round(z / lens.zoom_step) * lens.zoom_step + 0.25 * lens.zoom_step, lens.zoom_max)
            z = max(z, 1.0)
        p = lens.percent_for_zoom(z)
        return ZoomCommand(ZOOM_TYPE_RANGE, p), math.log(lens.zoom_for_percent(p))

    def _start_range_round(self, cmd: ZoomCommand, u_cmd: float, t_s: float) -> ZoomCommand:
        self._round = _Round(t_cmd=t_s, p_before=self._level_before(t_s), u_cmd=u_cmd, p_cmd=cmd.value)
        self._last_range_cmd = (t_s, cmd.value)
        return self._send(cmd, t_s)

    def _range_next(self, t_s: float) -> ZoomCommand | None:
        lens, p = self.lens, self.params
        assert lens is not None and self._target is not None
        if self._dirty:
            self._dirty = False
            cmd, u_cmd = self._range_command(self._invert_map(math.log(self._goal_zoom(self._target))))
            return self._start_range_round(cmd, u_cmd, t_s)
        if self._queued is not None:
            cmd, self._queued = self._queued, None
            return self._start_range_round(cmd, math.log(lens.zoom_for_percent(cmd.value)), t_s)
        r = self._round
        if r is None or r.closed:
            return None
        if ((r.need_poll or self._poll_mode) and r.poll_t is None and t_s >= r.t_cmd + p.settle_s
                and ZOOM_TYPE_CONTINUOUS not in self._refused):
            r.need_poll = False
            r.poll_t = t_s
            return self._send(ZoomCommand(ZOOM_TYPE_CONTINUOUS, 0.0), t_s)
        return None

    def _remember(self, u_cmd: float, u_obs: float) -> None:
        """Add a settled (u_cmd, u_obs) to the map, dropping older points it contradicts."""
        eps = 1e-9
        keep = [(c, o) for c, o in self._memory
                if abs(c - u_cmd) > eps and not (c < u_cmd and o > u_obs + eps) and not (c > u_cmd and o < u_obs - eps)]
        keep.append((u_cmd, u_obs))
        self._memory = sorted(keep[-self.MEMORY_LEN:])

    def _invert_map(self, u_star: float) -> float:
        """The log-zoom to command for a reported log-zoom ``u_star``.

        The camera's map u_cmd -> u_obs is known at the anchors (0, 0) and (ln z_max, ln z_max)
        (0 % is 1x, 100 % is z_max) and at every settled round (of any target); it is inverted by
        a monotone cubic (Fritsch-Carlson) through those points, so the model's identity map is
        used until rounds show otherwise.
        """
        lens = self.lens
        assert lens is not None
        top = math.log(lens.zoom_max)
        if u_star <= 0.0 or top <= 0.0:
            return 0.0
        if u_star >= top:
            return top
        obs, cmd = [0.0], [0.0]
        top_cmd = top
        for c, o in self._memory:  # sorted by c, o non-decreasing
            if o >= top - 1e-12:
                top_cmd = min(top_cmd, c)  # already at the top from c on
            elif o <= obs[-1] + 1e-12:  # a flat (a reported step): its bound on the side of u_star
                if u_star > o:
                    cmd[-1] = max(cmd[-1], c)
            else:
                obs.append(o)
                cmd.append(c)
        obs.append(top)
        cmd.append(max(top_cmd, cmd[-1]))
        return min(max(pchip_interp(u_star, obs, cmd), 0.0), top)

    def _goal_zoom(self, target: float) -> float:
        """The reported zoom to aim at: the target's, or with a multiplier step its best step."""
        lens = self.lens
        assert lens is not None
        z = lens.zoom_for_hfov(target)
        if lens.zoom_step <= 0.0:
            return z
        lo = max(1.0, math.floor(z / lens.zoom_step + 1e-9) * lens.zoom_step)
        hi = min(lens.zoom_max, lo + lens.zoom_step)
        return min((lo, hi), key=lambda q: abs(lens.hfov_for_zoom(q) - target))

    def _range_feedback(self, t_s: float) -> None:
        lens, p, r = self.lens, self.params, self._round
        assert lens is not None
        if r is None or self._target is None:
            return
        if r.closed:
            self._recheck_settled()
            return
        t_from = r.t_cmd if r.poll_t is None else r.poll_t
        if t_s < t_from + p.settle_s:
            return
        if self._poll_mode and r.poll_t is None and ZOOM_TYPE_CONTINUOUS not in self._refused:
            return  # wait for the stop that refreshes zoomLevel
        p_obs = self._still_level(t_from)
        if p_obs is None:
            return
        step_pct = 100.0 * lens.zoom_step / (lens.zoom_max - 1.0) if lens.zoom_max > 1.0 else 0.0
        unmoved = (r.p_before is not None and abs(p_obs - r.p_before) <= 1e-6
                   and abs(r.p_cmd - r.p_before) > max(0.5, 1.5 * step_pct))
        if unmoved:
            if r.poll_t is None and p.poll_stale_with_stop and ZOOM_TYPE_CONTINUOUS not in self._refused:
                logger.info("zoom: zoomLevel did not move after RANGE %.1f %%: refreshing it with a stop", r.p_cmd)
                r.need_poll = True
                return
            self._unmoved_rounds += 1  # a refreshed level that did not move is a reading: the loop pushes on
            if self._unmoved_rounds >= p.frozen_after_rounds:
                logger.warning("zoom: zoomLevel stays at %.1f %% through %d RANGE commands: open loop (HFOV from "
                               "the model of the command)", p_obs, self._unmoved_rounds)
                self._frozen = True
                r.closed = True
                cmd, _ = self._range_command(math.log(self._goal_zoom(self._target)))  # the model's command
                if abs(cmd.value - r.p_cmd) > 1e-9:
                    self._queued = cmd
                return
        else:
            self._unmoved_rounds = 0
            if r.poll_t is not None and not self._poll_mode:
                logger.info("zoom: zoomLevel follows RANGE only after a stop: every RANGE command is followed by one")
                self._poll_mode = True
        r.closed = True
        self._rounds += 1
        u_obs = math.log(lens.zoom_for_percent(p_obs))
        self._remember(r.u_cmd, u_obs)
        err = abs(lens.hfov_for_percent(p_obs) - self._target)
        if err <= self._tol_for(self._target):
            self._mark_settled()
            return
        self._settled = False
        if not self._round_budget_left():
            return
        u_goal = math.log(self._goal_zoom(self._target))
        cmd, _ = self._range_command(self._invert_map(u_goal))
        if abs(cmd.value - r.p_cmd) <= 1e-9 and lens.zoom_step > 0.0:  # the map says "same": one step on
            cmd, _ = self._range_command(r.u_cmd + math.copysign(math.log1p(lens.zoom_step / math.exp(r.u_cmd)),
                                                                 u_goal - u_obs))
        if abs(cmd.value - r.p_cmd) <= 1e-9:
            logger.warning("zoom: RANGE %.2f %% cannot get closer to %.2f deg (level %.2f %%): stopping",
                           cmd.value, math.degrees(self._target), p_obs)
            self._gave_up = True
            return
        self._queued = cmd

    def _recheck_settled(self) -> None:
        """After a closed round: a level that has moved off the target (still) opens a new round."""
        lens, r = self.lens, self._round
        assert lens is not None and r is not None and self._target is not None
        if self._gave_up or self._queued is not None or self._frozen:
            return
        t_from = r.t_cmd if r.poll_t is None else r.poll_t
        p_obs = self._still_level(t_from)
        if p_obs is None or self._usable_level() is None:
            return
        err = abs(lens.hfov_for_percent(p_obs) - self._target)
        if err > 2.0 * self._tol_for(self._target) and self._settled:
            logger.info("zoom: the zoom moved off the target (%.2f deg off): re-commanding", math.degrees(err))
            self._settled = False
            self._dirty = True
            self._method_seen = self.method

    # ------------------------------------------------------------------ continuous

    def _stop_due(self, t_s: float) -> bool:
        r = self._round
        return r is not None and r.phase == "pulse" and t_s >= r.t_stop_plan

    def _continuous_next(self, t_s: float) -> ZoomCommand | None:
        lens = self.lens
        assert lens is not None and self._target is not None
        r = self._round
        if r is not None and r.phase == "pulse":
            if t_s >= r.t_stop_plan:
                r.phase, r.t_stop = "settling", t_s
                return self._send(ZoomCommand(ZOOM_TYPE_CONTINUOUS, 0.0), t_s)
            return None
        if self._dirty:
            self._dirty = False
            if r is None or r.closed or self._usable_level() is None:
                # a stop first: it probes the type, and makes the camera report its zoom
                self._round = _Round(t_cmd=t_s, p_before=self._level_before(t_s), phase="probe")
                return self._send(ZoomCommand(ZOOM_TYPE_CONTINUOUS, 0.0), t_s)
        if self._queued is not None and r is not None and r.phase == "queued":
            cmd, self._queued = self._queued, None
            r.phase, r.t_cmd, r.t_stop_plan = "pulse", t_s, t_s + r.pulse_s
            return self._send(cmd, t_s)
        return None

    def _continuous_feedback(self, t_s: float) -> None:
        lens, p, r = self.lens, self.params, self._round
        assert lens is not None
        if r is None or self._target is None or r.closed or r.phase in ("pulse", "queued"):
            return
        t_from = r.t_cmd if r.phase == "probe" else (r.t_stop if r.t_stop is not None else r.t_cmd)
        if t_s < t_from + p.settle_s:
            return
        p_obs = self._still_level(t_from)
        if p_obs is None:
            return
        r.closed = True
        u_obs = math.log(lens.zoom_for_percent(p_obs))
        if r.phase == "settling":
            self._rounds += 1
            self._learn_rate(r, u_obs)
        err = abs(lens.hfov_for_percent(p_obs) - self._target)
        if err <= self._tol_for(self._target):
            self._mark_settled()
            return
        self._settled = False
        if not self._round_budget_left():
            return
        u_star = math.log(lens.zoom_for_hfov(self._target))
        e = u_star - u_obs
        direction = 1 if e > 0 else -1
        at_end = (direction > 0 and p_obs >= 100.0 - 1e-6) or (direction < 0 and p_obs <= 1e-6)
        if at_end:
            logger.warning("zoom: continuous zoom is at the end of its range, %.2f deg is out of reach",
                           math.degrees(self._target))
            self._gave_up = True
            return
        dur = min(max(abs(e) / self._rate, p.min_pulse_s), p.max_pulse_s)
        self._round = _Round(t_cmd=t_s, p_before=p_obs, phase="queued", direction=direction, pulse_s=dur,
                             u_before=u_obs)
        self._queued = ZoomCommand(ZOOM_TYPE_CONTINUOUS, float(direction))

    def _learn_rate(self, r: _Round, u_obs: float) -> None:
        lens = self.lens
        assert lens is not None
        if r.u_before is None or r.t_stop is None:
            return
        dt = r.t_stop - r.t_cmd
        du = (u_obs - r.u_before) * r.direction
        at_end = u_obs <= 1e-9 or u_obs >= math.log(lens.zoom_max) - 1e-9
        # a short pulse or a move of a few reported steps says little about the rate
        resolution = 3.0 * math.log1p(lens.zoom_step / math.exp(u_obs)) if lens.zoom_step > 0.0 else 0.0
        if dt < 4.0 * self.params.min_pulse_s or du <= resolution or at_end:
            return
        rate = min(max(du / dt, self._rate / 4.0), self._rate * 4.0)
        logger.debug("zoom: continuous rate %.3f -> %.3f /s", self._rate, rate)
        self._rate = rate
