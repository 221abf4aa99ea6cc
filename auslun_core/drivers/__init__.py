"""Driver shells behind small Protocols: the only code that touches sockets, threads, clocks,
cv2 and pymavlink.

The core never reads a clock or a socket: drivers stamp what they observe with their own time,
and the core talks to them through the Protocols of :mod:`auslun_core.interfaces` (one
:class:`DriverSet` per link; the core defines them, the shells implement them).  The simulated
drivers, pure and stepped by the world, are
:mod:`auslun_core.sim.drivers`.

=================  ========================================================================
package / module   role
=================  ========================================================================
``mavlink``        the drivers over a MAVLink 2 link (pymavlink); wire contract ``docs/mavlink.md``
``video``          camera video over TCP and the OpenCV vision detector on it
``vehicle_sim``    the simulated vehicle behind a real MAVLink endpoint, with rendered video
=================  ========================================================================

May import the core (``auslun_core`` outside ``cli``) and, in the sub-packages, pymavlink, cv2,
sockets, threading and the clock; never ``gcs_server`` or ``auslun_core.cli``.  This package
itself loads only :mod:`~auslun_core.interfaces` (no pymavlink, no cv2), whose names it
re-exports: import the shells by
their package (``from auslun_core.drivers.mavlink import MavlinkLink``).
"""

from auslun_core.interfaces import DatalinkDriver, DetectorDriver, DriverSet, LaserDriver, PodDriver, PoseDriver

__all__ = ["DatalinkDriver", "DetectorDriver", "DriverSet", "LaserDriver", "PodDriver", "PoseDriver"]
