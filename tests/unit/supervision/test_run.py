"""MissionRun on the frame clock (poll): the supervisor steps once per new frame of a driver set whose
clock is not ours."""

from __future__ import annotations

import numpy as np
import pytest

from auslun_core.sim.drivers import sim_driver_set
from auslun_core.sim.runner import supervisor_for
from auslun_core.sim.scenario import load_scenario
from auslun_core.sim.world import World, WorldParams
from auslun_core.supervision.modes import Mode, OperatorCommand
from auslun_core.supervision.run import MissionRun


def _mission(duration_s: float = 1e9) -> tuple[World, MissionRun]:
    rng = np.random.default_rng(4)
    sc = load_scenario("corridor", rng)
    world = World(sc, WorldParams(), rng)
    return world, MissionRun(sim_driver_set(world), supervisor_for(sc), duration_s=duration_s, real_link=True)


def test_steps_only_on_a_new_frame_and_starts_the_search() -> None:
    world, m = _mission()
    world.advance(0.1)
    first = m.poll()
    assert first is not None and any(e["kind"] == "mode" and e["to"] == "SEARCH" for e in first)
    assert m.poll() is None and m.frames == 1  # same frame: nothing to do
    for _ in range(20):
        world.advance(0.1)
        assert m.poll() is not None
    assert m.frames == 21 and m.t_s == pytest.approx(world.t_s)
    st = m.state()
    assert st.mode is Mode.SEARCH and st.truth is None and st.pod is not None and st.pod.hfov_rad > 0
    assert st.link is not None and (st.link.ok, st.link.frames) == (True, 21)


def test_operator_abort_and_the_time_limit() -> None:
    world, m = _mission()
    world.advance(0.1)
    m.poll()
    m.command(OperatorCommand("abort"))
    world.advance(0.1)
    m.poll()
    assert m.done and m.outcome == "aborted"
    s = m.summary()
    assert s["outcome"] == "aborted" and s["target_error_m"] is None and s["modes"][-1]["mode"] == "ABORTED"
    world, m = _mission(duration_s=2.0)
    while not m.done:
        world.advance(0.1)
        m.poll()
    assert m.outcome == "timeout" and 1.9 <= world.t_s <= 2.3
    with pytest.raises(ValueError, match="duration_s"):
        MissionRun(m.drivers, m.supervisor, duration_s=0.0)


def test_reports_between_frames_are_not_lost() -> None:
    """A laser return that arrives while the frame has not changed waits for the next frame
    (polling between frames must not consume it)."""
    world, m = _mission()
    real = m.drivers.detector
    frozen: list[tuple[float, tuple]] = []

    class Late:
        def detections(self):  # the video frame lags: hold it while ``frozen`` is set
            return frozen[0] if frozen else real.detections()

    m.drivers.detector = Late()
    world.advance(0.1)
    assert m.poll() is not None
    frozen.append(real.detections())
    got = 0
    for _ in range(30):  # 3 s of datalink reports (1 Hz) while the frame stays the same
        world.advance(0.1)
        assert m.poll() is None
    frozen.clear()
    world.advance(0.1)
    seen_ranges = []
    orig = m.supervisor.step

    def spy(obs, cmds=()):
        seen_ranges.append(obs.datalink_range_m)
        return orig(obs, cmds)

    m.supervisor.step = spy  # type: ignore[method-assign]
    assert m.poll() is not None
    got = sum(r is not None for r in seen_ranges)
    assert got == 1  # the latest report that arrived meanwhile reaches the supervisor


def test_track_lifecycle_events_reach_the_mission_record() -> None:
    """The estimators' (re-)initialisations are supervisor events of kind ``track`` in the run's
    record, with the track and whether it was a re-initialisation."""
    from auslun_core.sim.runner import Simulator

    sim = Simulator(load_scenario("corridor", np.random.default_rng([3, 1])), 3)
    while not sim.done and sim.t_s < 60.0:
        sim.tick()
    track = [e for e in sim.run.events if e["kind"] == "track"]
    assert {e["track"] for e in track} == {"target", "usv"}
    first = {e["track"]: e for e in reversed(track)}
    assert all(not e["reinitialised"] and "initialised from 2 consistent" in e["reason"] for e in first.values())
    c = sim.run.result().estimator
    assert all(c[k]["reinitialisations"] == sum(e["reinitialised"] for e in track if e["track"] == k)
               for k in ("target", "usv"))


def test_video_link_changes_are_events_and_frames_pause_the_supervisor() -> None:
    """A detector on a video stream says how the stream is; each change is a ``video_link`` event
    with its reason, and without new frames the supervisor is not stepped."""
    world, m = _mission()

    class _VideoDetector:
        def __init__(self, inner: object) -> None:
            self.inner = inner
            self.video_state = "streaming"

        def detections(self):  # type: ignore[no-untyped-def]
            return self.inner.detections()  # type: ignore[attr-defined]

    det = _VideoDetector(m.drivers.detector)
    m.drivers.detector = det  # type: ignore[misc]
    world.advance(0.1)
    first = m.poll()
    assert first is not None and not any(e["kind"] == "video_link" for e in first)  # streaming from the start
    det.video_state = "stalled"
    out = m.poll()  # no new frame: the event alone
    assert out is not None and [e["kind"] for e in out] == ["video_link"]
    assert out[0]["state"] == "stalled" and "holds" in out[0]["reason"] and m.frames == 1
    assert m.poll() is None  # nothing new: no event twice
    det.video_state = "streaming"
    world.advance(0.1)
    back = m.poll()
    assert back is not None and back[0]["kind"] == "video_link" and back[0]["state"] == "streaming" and m.frames == 2
    assert [e["state"] for e in m.events if e["kind"] == "video_link"] == ["stalled", "streaming"]
