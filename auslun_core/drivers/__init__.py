"""Driver shells behind small Protocols: the only code that touches sockets, threads, clocks,
cv2 and pymavlink.

The core never reads a clock or a socket: drivers stamp what they observe with their own time,
and the supervisor's shell talks to them through the Protocols of :mod:`auslun_core.drivers.base`
(one :class:`DriverSet` per link).  The simulated drivers, pure and stepped by the world, are
:mod:`auslun_core.sim.drivers`.

=================  ========================================================================
package / module   role
=================  ========================================================================
``base``           the Protocols (pod, laser, datalink, detector, pose) and :class:`DriverSet`
``mavlink``        the drivers over a MAVLink 2 link (pymavlink); wire contract ``docs/mavlink.md``
``video``          camera video over TCP and the OpenCV vision detector on it
``vehicle_sim``    the simulated vehicle behind a real MAVLink endpoint, with rendered video
=================  ========================================================================

May import the core (``auslun_core`` outside ``cli``) and, in the sub-packages, pymavlink, cv2,
sockets, threading and the clock; never ``gcs_server`` or ``auslun_core.cli``.  This package
itself loads only :mod:`~auslun_core.drivers.base` (no pymavlink, no cv2): import the shells by
their package (``from auslun_core.drivers.mavlink import MavlinkLink``).
"""

from auslun_core.drivers.base import DatalinkDriver, DetectorDriver, DriverSet, LaserDriver, PodDriver, PoseDriver

__all__ = ["DatalinkDriver", "DetectorDriver", "DriverSet", "LaserDriver", "PodDriver", "PoseDriver"]
