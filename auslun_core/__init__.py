"""AUSLUN core: the pure, deterministic decision code of the ground-control station.

Planner (:mod:`.planning`), plan metrics (:mod:`.coverage`), frames and camera model
(:mod:`.frames`, :mod:`.camera`) and mission files (:mod:`.mission`).  Nothing here reads a
clock, opens a socket or keeps module-level state; radians inside, degrees at the edges.
"""

__version__ = "0.1.0"
