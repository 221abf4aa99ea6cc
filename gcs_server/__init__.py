"""AUSLUN ground-control station server (FastAPI, websockets, viser, SQLite): the real-time
shell around :mod:`auslun_core`.

``app`` (``create_app(settings)``), ``settings``, ``store`` (SQLite, WAL), ``runtime`` (drives
the one :class:`~auslun_core.supervision.run.MissionRun` on the simulator or a MAVLink link),
``vehicle`` (the MAVLink vehicle link), ``schemas`` (the wire models, degrees; the live
``StateMessage``), ``geo`` (GeoJSON/KML to the local frame), ``scene/`` (the viser 3D scene),
``api/`` (one router per resource).

May import all of :mod:`auslun_core`; nothing in :mod:`auslun_core` outside the command line
imports it.
"""
