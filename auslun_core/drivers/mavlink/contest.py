"""Who else is driving our pod: another controller taking the gimbal, moving it, or zooming it.

Pure code (no sockets, threads or clock; every time is an argument, seconds on one monotonic
clock), fed by :class:`~auslun_core.drivers.mavlink.pod.MavlinkPod`.  Behind a router (MAVProxy,
mavlink-router) or on a shared radio, another GCS (QGroundControl at 255/190, a MAVProxy console)
can command the same pod.  What reaches us of that, and what :class:`ControlWatch` makes of it:

=====================================  ===========================================================
Evidence                               Notice / fault
=====================================  ===========================================================
GIMBAL_MANAGER_STATUS primary control  ``control``: the gimbal was taken (fault until it is ours
names someone else (after we had it)   again: the operator takes it back, nothing does it
                                       behind their back), or given back
a COMMAND_ACK of a pod command         ``command``: who sent what and the answer (ACCEPTED or not);
(:data:`POD_COMMANDS`) addressed to    the same attempt repeated within ``repeat_s`` is counted
another system/component               and reported once per ``repeat_s`` (no event storm)
the zoom leaves where it settled on    ``zoom``: fault until our zoom loop has it settled again (it
our command, with no new command       re-commands within its re-send period)
the angles leave our settled command   ``angles``: the same for pitch/yaw (a gimbal without
for ``angle_samples`` status messages  arbitration, or a manual RC input)
=====================================  ===========================================================

A GIMBAL_MANAGER_SET_PITCHYAW that the gimbal manager ignores (the sender is not the primary
controller) changes nothing, and no router forwards one GCS's messages to another, so it cannot
be seen and needs no alarm; one that does move the pod is caught by the angle check.

"Settled" (held) means: the feedback has been at the command since it was last changed by more
than a small correction.  The supervisor's tracking corrections and sweep points are small steps
(below ``angle_off_rad``) and keep the hold; a slew or a new zoom clears it until the pod is there.
Angles are radians, HFOV radians; the notices' texts give degrees (they are for the operator).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from auslun_core.drivers.mavlink.link import mavlink
from auslun_core.frames import wrap_angle_rad

#: commands that move, aim, zoom or re-assign the pod: an ACK of one to someone else is a notice
POD_COMMANDS: dict[int, str] = {
    int(getattr(mavlink, name)): name
    for name in ("MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW", "MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE",
                 "MAV_CMD_SET_CAMERA_ZOOM", "MAV_CMD_SET_CAMERA_FOCUS", "MAV_CMD_DO_MOUNT_CONTROL",
                 "MAV_CMD_DO_MOUNT_CONFIGURE", "MAV_CMD_DO_SET_ROI", "MAV_CMD_DO_SET_ROI_LOCATION",
                 "MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET", "MAV_CMD_DO_SET_ROI_NONE", "MAV_CMD_DO_SET_ROI_SYSID")
    if hasattr(mavlink, name)
}

#: notices kept until someone takes them (a server with no run keeps the newest)
NOTICES_KEPT = 200


def result_name(result: int) -> str:
    """``ACCEPTED``, ``DENIED``, ... for a MAV_RESULT value."""
    entry = mavlink.enums["MAV_RESULT"].get(int(result))
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


@dataclass(frozen=True)
class ControlWatchParams:
    """Thresholds of :class:`ControlWatch`.

    Attributes:
        angle_off_rad: an axis this far from a held command is off it; a command that moved more
            than this less ``angle_tol_rad`` from where the hold was confirmed is a slew (the hold
            starts again).  10 deg: a hovering UAV's reported pod angles wander by up to 8 deg
            about a held command (the simulated hover's attitude jitter through the gimbal's
            attitude: p99 4.6 deg, max 8.2 deg over two whole missions), so a smaller move by
            another controller cannot be told from the hover and is left to the ACK notices.
        angle_tol_rad: an axis within this of its command is at it (the hold, and the end of an
            angle fault).
        angle_samples: consecutive off samples before an angle notice (0.3 s at the 10 Hz
            gimbal attitude: one stray sample is noise).
        zoom_off_rad, zoom_off_fraction: the HFOV is off a held command beyond the larger of
            ``zoom_off_rad`` and ``zoom_off_fraction`` times the command.
        repeat_s: one notice per this period for the same repeated attempt.
    """

    angle_off_rad: float = math.radians(10.0)
    angle_tol_rad: float = math.radians(1.5)
    angle_samples: int = 3
    zoom_off_rad: float = math.radians(1.0)
    zoom_off_fraction: float = 0.02
    repeat_s: float = 1.0


class ControlWatch:
    """Detects another controller on our pod (the module docstring); notices and a fault."""

    def __init__(self, ours: tuple[int, int], params: ControlWatchParams | None = None) -> None:
        self.ours = ours
        self.params = params if params is not None else ControlWatchParams()
        self.taken_by: tuple[int, int] | None = None
        #: how many contests were seen (each notice but the "given back" ones)
        self.contests = 0
        self._had_control = False
        self._cmd: tuple[float, float, float] | None = None  # pitch, yaw, hfov
        self._hold_ref: tuple[float, float] | None = None  # the angles command last seen reached
        self._angles_held = self._zoom_held = False
        self._zoom_ref: float | None = None  # the HFOV the zoom last settled at
        self._angles_off = self._zoom_off = False
        self._off_samples = 0
        self._notices: deque[dict[str, Any]] = deque(maxlen=NOTICES_KEPT)  # until taken
        #: the last notices, for a status page (kept after they are taken)
        self.recent: deque[dict[str, Any]] = deque(maxlen=10)
        self._repeats: dict[tuple[tuple[int, int], str, str], list[float]] = {}  # key -> [first t, count]

    # ------------------------------------------------------------------ inputs
    def on_command(self, pitch_rad: float, yaw_rad: float, hfov_rad: float) -> None:
        """Our own pod command (each time it is given)."""
        old = self._cmd
        self._cmd = (pitch_rad, yaw_rad, hfov_rad)
        ref = self._hold_ref
        if ref is not None:  # small steps keep the hold; small steps adding up to a slew do not
            step = max(abs(pitch_rad - ref[0]), abs(float(wrap_angle_rad(yaw_rad - ref[1]))))
            if step > self.params.angle_off_rad - self.params.angle_tol_rad:
                self._angles_held, self._hold_ref = False, None
        if old is not None and hfov_rad != old[2]:
            self._zoom_held, self._zoom_ref = False, None
            self._zoom_off = False  # our own new zoom: whatever was off is superseded

    def on_angles(self, pitch_rad: float, yaw_rad: float, t_s: float) -> None:
        """The pod's reported angles (body-relative, as the command)."""
        if self._cmd is None:
            return
        p = self.params
        err = max(abs(pitch_rad - self._cmd[0]), abs(float(wrap_angle_rad(yaw_rad - self._cmd[1]))))
        if err <= p.angle_tol_rad:
            self._angles_held, self._off_samples = True, 0
            self._hold_ref = (self._cmd[0], self._cmd[1])
            if self._angles_off:
                self._angles_off = False
                self._notice(t_s, "angles", "the gimbal is at our command again", contest=False)
            return
        if not self._angles_held or self._angles_off or err <= p.angle_off_rad:
            self._off_samples = 0
            return
        self._off_samples += 1
        if self._off_samples >= p.angle_samples:
            self._angles_off = True
            self._notice(t_s, "angles", f"the gimbal moved {math.degrees(err):.1f} deg off our command without a "
                         "command from us: another controller (or a manual input) is moving it")

    def on_hfov(self, hfov_rad: float, at_zoom: bool, t_s: float) -> None:
        """The frames' HFOV as the pod reports it, and whether our zoom loop has it settled at our
        command.  "Off" is measured from the HFOV it settled at (a camera with zoom steps settles
        up to half a step from the command)."""
        if self._cmd is None:
            return
        p = self.params
        if at_zoom:
            self._zoom_held, self._zoom_ref = True, hfov_rad
            if self._zoom_off:
                self._zoom_off = False
                self._notice(t_s, "zoom", "the zoom is at our command again", contest=False)
            return
        ref = self._zoom_ref
        if not self._zoom_held or ref is None or self._zoom_off:
            return
        if abs(hfov_rad - ref) > max(p.zoom_off_rad, p.zoom_off_fraction * ref):
            self._zoom_off = True
            self._notice(t_s, "zoom", f"the zoom moved to {math.degrees(hfov_rad):.1f} deg HFOV from our "
                         f"{math.degrees(ref):.1f} deg without a command from us: another controller "
                         "zoomed; ours re-commands it")

    def on_primary(self, primary: tuple[int, int], t_s: float) -> None:
        """GIMBAL_MANAGER_STATUS primary control (sysid, compid)."""
        if primary == self.ours:
            if self.taken_by is not None:
                self._notice(t_s, "control", "gimbal control is ours again", contest=False)
            self.taken_by, self._had_control = None, True
        elif self._had_control and primary != (0, 0) and primary != self.taken_by:
            self.taken_by = primary
            self._notice(t_s, "control", f"gimbal control taken by {primary[0]}/{primary[1]}: our commands "
                         "are refused until the operator takes it back", by=primary)

    def on_foreign_ack(self, by: tuple[int, int], command: int, result: int, t_s: float) -> None:
        """A COMMAND_ACK from the vehicle addressed to ``by`` (not us)."""
        name = POD_COMMANDS.get(int(command))
        if name is None:
            return
        key = (by, name, result_name(result))
        rep = self._repeats.get(key)
        if rep is not None and t_s - rep[0] < self.params.repeat_s:
            rep[1] += 1
            return
        self._repeats[key] = [t_s, 0.0]
        self._command_notice(key, 1, t_s)

    def service(self, t_s: float) -> None:
        """Report the attempts repeated since their last notice, once per ``repeat_s``."""
        for key, rep in list(self._repeats.items()):
            if t_s - rep[0] < self.params.repeat_s:
                continue
            if rep[1] > 0:
                self._command_notice(key, int(rep[1]), t_s)
                self._repeats[key] = [t_s, 0.0]
            else:
                del self._repeats[key]

    # ------------------------------------------------------------------ outputs
    @property
    def fault(self) -> str | None:
        """Why the pod is not following us now (None: it is)."""
        if self.taken_by is not None:
            return f"gimbal control taken by {self.taken_by[0]}/{self.taken_by[1]}"
        if self._zoom_off:
            return "the zoom was changed by another controller"
        if self._angles_off:
            return "the gimbal was moved by another controller"
        return None

    def note(self, what: str, reason: str, t_s: float) -> None:
        """A notice that is no contest (e.g. the operator takes the gimbal back)."""
        self._notice(t_s, what, reason, contest=False)

    def take_notices(self) -> list[dict[str, Any]]:
        """The notices since the last call (oldest first)."""
        out = list(self._notices)
        self._notices.clear()
        return out

    def _command_notice(self, key: tuple[tuple[int, int], str, str], count: int, t_s: float) -> None:
        (sysid, compid), name, result = key
        times = "" if count == 1 else f" ({count} times in {self.params.repeat_s:g} s)"
        self._notice(t_s, "command", f"another GCS ({sysid}/{compid}) sent {name}{times}: {result}",
                     by=(sysid, compid), command=name, result=result, count=count)

    def _notice(self, t_s: float, what: str, reason: str, *, contest: bool = True,
                by: tuple[int, int] | None = None, **extra: Any) -> None:
        if contest:
            self.contests += 1
        rec: dict[str, Any] = {"t_wall": t_s, "what": what, "reason": reason, "contest": contest}
        if by is not None:
            rec["by"] = f"{by[0]}/{by[1]}"
        rec.update(extra)
        self._notices.append(rec)
        self.recent.append(rec)


__all__ = ["NOTICES_KEPT", "POD_COMMANDS", "ControlWatch", "ControlWatchParams", "result_name"]
