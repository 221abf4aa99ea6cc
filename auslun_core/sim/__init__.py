"""The pure seeded world the core is tested and measured in.

* :mod:`.scenario`: a mission plus its world (target, USV dock region, traffic, fault
  schedule, duration), from a shipped case or a file;
* :mod:`.world_params`, :mod:`.world`: the simulated pod, UAV, vessels, detector, laser,
  datalink and fault modes, advanced tick by tick;
* :mod:`.measurement_chain`: the seeded bearing-range measurement chain of one vessel, in the
  log form ``auslun estimate`` reads (the estimator's bench);
* :mod:`.drivers`: the five drivers over a world (the shapes of the driver protocols);
* :mod:`.runner`: one simulated mission (world, drivers, supervisor) run to its end;
* :mod:`.campaign`: many seeded runs and their statistics.

Every random draw comes from a ``numpy.random.Generator`` passed in (or made from an explicit
seed): the same seed and the same commands give the same run, bit for bit.  Simulated time
only; no clock, no sockets, no threads.  May import the core (:mod:`auslun_core.mission`,
:mod:`~auslun_core.camera`, :mod:`~auslun_core.frames`, :mod:`~auslun_core.observation`,
:mod:`~auslun_core.params`, :mod:`~auslun_core.planning`, :mod:`~auslun_core.estimation`,
:mod:`~auslun_core.supervision`), numpy and shapely; not :mod:`auslun_core.drivers`,
:mod:`auslun_core.cli` or ``gcs_server``.

Nothing is imported here: ``import auslun_core.sim.scenario`` does not load the supervisor.
"""
