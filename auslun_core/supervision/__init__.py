"""Supervision: the mission's decisions, pure and synchronous.

``modes`` (Mode, Trigger, the transition table, operator commands), ``supervisor`` (the state
machine of the paper's Algorithm 1), ``pointing`` (its parameters and pod commands),
``sightings`` (the USV in the laser beam, the target seen in passing), ``revisit`` (when the pod
revisits a moving target), ``executor`` (flies a scan plan), ``guidance`` (the USV's navigation
command and the intercept point), ``recovery`` (FOV expansion and spiral), ``run`` (the one
mission run: loop step, result and live state in SI units).

May import the core (observation, camera, frames, params, types, planning, estimation); never
sim/, drivers/, cli/, gcs_server, nor threads, sockets, clocks or I/O.
"""

from auslun_core.supervision.modes import (
    INITIAL_MODE,
    MODE_COLOURS,
    MODE_LABELS,
    TERMINAL_MODES,
    TRANSITIONS,
    Mode,
    OperatorCommand,
    OperatorKind,
    Trigger,
)

__all__ = ["INITIAL_MODE", "MODE_COLOURS", "MODE_LABELS", "TERMINAL_MODES", "TRANSITIONS", "Mode", "OperatorCommand",
           "OperatorKind", "Trigger"]
