"""AUSLUN core: the decision code of the ground-control station, and the shells that drive it.

The pure core, deterministic and synchronous (no clock, no socket, no thread, no module-level
state; radians inside, degrees at the edges):

* :mod:`.types`, :mod:`.params` (the paper's parameter table, once), :mod:`.frames`,
  :mod:`.camera`, :mod:`.observation`, :mod:`.interfaces` (the driver Protocols),
  :mod:`.mission` and :mod:`.measlog` (the file formats);
* :mod:`.planning` (the pod-search planner), :mod:`.estimation` (the gated bearing-range
  tracker), :mod:`.supervision` (the state machine and the one mission run), :mod:`.sim` (the
  seeded world).

The shells, which may import the core but which the core never imports: :mod:`.drivers`
(MAVLink, video, the simulated vehicle) and :mod:`.cli` (the ``auslun`` command).  The
layering is enforced by the import-linter contracts of ``pyproject.toml`` (``make lint``).
"""

__version__ = "0.1.0"
