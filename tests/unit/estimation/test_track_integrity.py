"""Property-based adversarial tests of track integrity (:mod:`auslun_core.estimation.initiation`):
wherever hypothesis puts a datalink fault, the default tracker must keep its confidence honest.

The property, on every run: no more than 5 s (frames x 0.1 s, counting frames with a valid
estimate) with the horizontal error above 5 sigma, sigma = sqrt(P_xx + P_yy) of the estimate;
and, so that a run cannot pass by never starting a track, the track starts within a bounded
time and ends within 25 m of the truth.

Faults are placed by editing the log columns of a clean seeded run (no bearing-outlier bursts,
dropouts or random range gaps: only the drawn faults), then the log is replayed:

1. one outlier range (+-40..200 m, a multiple of the 10 m datalink quantum) as the first,
   second or third datalink range of the log, the vessel 600-1000 m out;
2. an outlier burst (3-8 consecutive ranges, optionally with a bearing burst) on the first
   ranges after a 5-20 s datalink gap;
3. a 30 s datalink gap while the vessel turns.

For cases 1 and 2 a fixed example shows the check can fail: the same faults replayed through
the paper's rule (a track started on the first gated frame, no divergence re-initialisation, no
speed constraint) break the property; they break it too with the divergence re-initialisation
really off (``reinit_holdoff_s=inf``: see the last test, ``divergence_ranges=0`` is not).  Case 3
has none: in 600 random placements the paper's rule never broke the property, nor in 350 with
the re-initialisation really off (the worst of 150 of them peaked at 3.4 sigma): a 30 s outage
in a turn, with the bearings still fused, is not a fault that rule gets wrong on this chain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

from auslun_core.estimation import TrackerParams, VesselTracker
from auslun_core.estimation.track import TrackEstimate
from auslun_core.measlog import observations
from auslun_core.sim.measurement_chain import ChainParams, SimulatedRun, simulate_run

#: a measurement chain without outliers, dropouts, missed detections, low confidence or range
#: gaps: the only faults are the ones placed by the test
CLEAN = ChainParams(outlier_rate_hz=0.0, dropout_rate_hz=0.0, detection_prob=1.0, low_confidence_prob=0.0,
                    range_gap_prob=0.0)
#: the paper's rule for starting and keeping a track (the gates and the schedule as by default)
OLD_RULE = TrackerParams(init_frames=1, divergence_ranges=0, reacquire_gap_s=0.0, nis_window=0,
                         speed_constraint=False)

DT_S = 0.1  # frame period of the simulated logs
RANGE_EVERY = 10  # a datalink range every 10th frame (1 Hz at 10 Hz)
QUANTUM_M = 10.0  # datalink quantum
K_SIGMA = 5.0
MAX_OVER_S = 5.0
MAX_FINAL_ERR_M = 25.0

#: an outlier range offset: +-40..200 m in multiples of the datalink quantum
OFFSETS_M = st.builds(lambda sign, k: sign * QUANTUM_M * k, st.sampled_from([-1.0, 1.0]), st.integers(4, 20))
SEEDS = st.integers(0, 10_000)
#: repeatable (derandomised, no example database); one failure reported (an AssertionError, for xfail);
#: no explain phase (it blanks the arguments of the falsifying example)
PROPERTY = settings(max_examples=100, deadline=None, derandomize=True, report_multiple_bugs=False,
                    phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink))


@dataclass
class Replay:
    """A replayed log and what the property looks at."""

    run: SimulatedRun
    tracker: VesselTracker
    ests: list[TrackEstimate]
    err_m: np.ndarray  # horizontal error per frame (NaN without an estimate)
    sigma_m: np.ndarray  # sqrt(P_xx + P_yy) per frame (inf without an estimate)

    @property
    def over_s(self) -> float:
        """Time with a valid estimate whose horizontal error exceeds K_SIGMA sigma (s)."""
        valid = np.isfinite(self.err_m)
        return float(np.count_nonzero(valid & (self.err_m > K_SIGMA * self.sigma_m))) * DT_S

    @property
    def first_valid_s(self) -> float:
        valid = np.flatnonzero(np.isfinite(self.err_m))
        return float(self.ests[valid[0]].t_s) if len(valid) else np.inf

    def summary(self) -> str:
        events = [(round(e.t_s, 1), e.event) for e in self.ests if e.event]
        ratio = np.where(np.isfinite(self.err_m), self.err_m / self.sigma_m, 0.0)
        k = int(np.argmax(ratio))
        return (f"over {self.over_s:.1f} s above {K_SIGMA:g} sigma, worst err/sigma {ratio[k]:.1f} at "
                f"t={self.ests[k].t_s:.1f} s (err {self.err_m[k]:.1f} m, reason {self.ests[k].reason}); "
                f"final err {self.err_m[-1]:.1f} m; first estimate at {self.first_valid_s:.1f} s; "
                f"events {events}; counters {self.tracker.counters}")


def clean_run(seed: int, motion: str, **kw) -> SimulatedRun:
    return simulate_run(np.random.default_rng(seed), motion=motion, source="datalink", params=CLEAN, **kw)


def edited(run: SimulatedRun) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in run.columns.items()}


def range_frames(cols: dict[str, np.ndarray]) -> np.ndarray:
    return np.flatnonzero(np.isfinite(cols["datalink_range_m"]))


def replay(run: SimulatedRun, cols: dict[str, np.ndarray], params: TrackerParams | None = None) -> Replay:
    tr = VesselTracker(params)
    ests = [tr.step(o) for o in observations(cols)]
    X = np.array([e.x for e in ests])
    err = np.hypot(X[:, 0] - run.truth_xyz_m[:, 0], X[:, 1] - run.truth_xyz_m[:, 1])
    sigma = np.array([e.position_sigma_m for e in ests])
    return Replay(run, tr, ests, err, sigma)


def check(r: Replay, *, start_within_s: float, case: str) -> None:
    """The property (module docstring); ``case`` says where the faults are."""
    assert r.first_valid_s <= start_within_s, f"{case}: {r.summary()}"
    assert r.over_s <= MAX_OVER_S, f"{case}: {r.summary()}"
    assert r.err_m[-1] < MAX_FINAL_ERR_M, f"{case}: {r.summary()}"


def breaks(r: Replay) -> bool:
    return r.over_s > MAX_OVER_S or not r.err_m[-1] < MAX_FINAL_ERR_M


# ============================================================================ faults
def early_outlier(seed: int, motion: str, which: int, offset_m: float) -> tuple[SimulatedRun, dict]:
    """Case 1: the ``which``-th (0-based) datalink range of the log off by ``offset_m``."""
    run = clean_run(seed, motion, range_band_m=(150.0, 2500.0), start_range_m=(600.0, 1000.0))
    cols = edited(run)
    k = range_frames(cols)[which]
    cols["datalink_range_m"][k] += offset_m
    return run, cols


def burst_after_gap(seed: int, motion: str, gap_start_s: float, gap_s: float, offsets_m: list[float],
                    yaw_deg: float = 0.0, yaw_delay_s: float = 0.0, yaw_s: float = 0.0) -> tuple[SimulatedRun, dict]:
    """Case 2: no datalink range in [gap_start_s, gap_start_s + gap_s); the first
    ``len(offsets_m)`` ranges after it off by ``offsets_m``; the pod yaw off by ``yaw_deg``
    for ``yaw_s`` from ``yaw_delay_s`` after the first of them."""
    run = clean_run(seed, motion)
    cols = edited(run)
    t = cols["t"]
    gap = (t >= gap_start_s - 1e-9) & (t < gap_start_s + gap_s - 1e-9)
    cols["datalink_range_m"][gap] = np.nan
    after = range_frames(cols)
    after = after[after > np.flatnonzero(gap)[-1]]
    for k, off in zip(after, offsets_m, strict=False):
        cols["datalink_range_m"][k] += off
    if yaw_deg and yaw_s > 0:
        b = int(after[0]) + int(round(yaw_delay_s / DT_S))
        cols["pod_yaw_deg"][b:b + int(round(yaw_s / DT_S))] += yaw_deg
    return run, cols


def gap_in_turn(seed: int, gap_start_s: float, gap_s: float = 30.0) -> tuple[SimulatedRun, dict]:
    """Case 3: no datalink range in [gap_start_s, gap_start_s + gap_s) on a curved run."""
    run = clean_run(seed, "curved")
    cols = edited(run)
    t = cols["t"]
    cols["datalink_range_m"][(t >= gap_start_s - 1e-9) & (t < gap_start_s + gap_s - 1e-9)] = np.nan
    return run, cols


# ============================================================================ 1. an early outlier range
@PROPERTY
@given(seed=SEEDS, motion=st.sampled_from(["straight", "curved"]), which=st.integers(0, 2), offset_m=OFFSETS_M)
def test_an_outlier_among_the_first_three_ranges_does_not_mislead_the_track(seed, motion, which, offset_m):
    run, cols = early_outlier(seed, motion, which, offset_m)
    check(replay(run, cols), start_within_s=5.0, case=f"early_outlier{(seed, motion, which, offset_m)}")


def test_the_papers_rule_breaks_the_property_on_an_early_outlier():
    # the first range 200 m long: the paper's rule starts the track on it, the innovation gate
    # then refuses the true ranges while the bearings keep the track confident
    run, cols = early_outlier(939, "straight", 0, 200.0)
    r = replay(run, cols, OLD_RULE)
    assert r.err_m[0] > 150.0  # it started on the outlier
    assert breaks(r), r.summary()
    assert r.over_s >= 2 * MAX_OVER_S, r.summary()


# ============================================================================ 2. an outlier burst after a gap
@st.composite
def bursts(draw: st.DrawFn) -> list[float]:
    """3-8 range offsets each drawn on its own.  One offset repeated (a stale relay) is a range
    bias, which no tracker can tell from motion while it lasts right after an outage (the
    vessel class may have moved that far): that case is
    test_a_range_bias_after_a_gap_is_left_within_4_true_ranges, a known limit."""
    n = draw(st.integers(3, 8))
    # independent outliers: consecutive ones differ (by 30 m at least), or they would be a bias
    return draw(st.lists(OFFSETS_M, min_size=n, max_size=n).filter(
        lambda xs: all(abs(a - b) >= 30.0 for a, b in zip(xs, xs[1:], strict=False))))


@PROPERTY
@given(seed=SEEDS, motion=st.sampled_from(["straight", "curved"]), gap_start=st.integers(200, 1000),
       gap=st.integers(50, 200), offsets_m=bursts(),
       yaw=st.none() | st.tuples(st.sampled_from([-1.0, 1.0]), st.floats(3.0, 6.0), st.integers(0, 30),
                                 st.integers(10, 20)))
# found by hypothesis (a divergence re-initialisation onto a stale relay's ranges): a 5 s gap
# at 20 s, then 4 ranges 40 m short
@example(seed=0, motion="straight", gap_start=200, gap=50, offsets_m=[-40.0] * 4, yaw=None)
def test_an_outlier_burst_right_after_a_datalink_gap_does_not_mislead_the_track(seed, motion, gap_start, gap,
                                                                                 offsets_m, yaw):
    # gap_start, gap in frames (20-100 s, 5-20 s); yaw: (sign, deg, delay from the first outlier
    # range and length, in frames)
    sign, deg, delay, length = yaw if yaw is not None else (0.0, 0.0, 0, 0)
    args = (seed, motion, gap_start * DT_S, gap * DT_S, offsets_m, sign * deg, delay * DT_S, length * DT_S)
    run, cols = burst_after_gap(*args)
    check(replay(run, cols), start_within_s=3.0, case=f"burst_after_gap{args}")


def test_the_papers_rule_breaks_the_property_on_an_outlier_burst_after_a_gap():
    # an 8 s gap at 48.5 s, then 3 ranges 130, 150 and 40 m long
    run, cols = burst_after_gap(45, "straight", 48.5, 8.1, [130.0, 150.0, 40.0])
    r = replay(run, cols, OLD_RULE)
    assert breaks(r), r.summary()
    assert r.over_s >= 2 * MAX_OVER_S, r.summary()


# ============================================================================ 3. a gap during a turn
@PROPERTY
@given(seed=SEEDS, gap_start=st.integers(200, 1000))
# found by this test: the first ranges after the gap, far from a track that ran off in the turn,
# were held back and not counted as refused, so the track was restarted only after 8 of them
@example(seed=4562, gap_start=571)
def test_a_30_s_datalink_gap_during_a_turn_does_not_mislead_the_track(seed, gap_start):
    run, cols = gap_in_turn(seed, gap_start * DT_S)
    check(replay(run, cols), start_within_s=3.0, case=f"gap_in_turn{(seed, gap_start * DT_S)}")


# ============================================================================ found on the way
def test_a_clean_curved_start_does_not_mislead_the_track():
    # found by random search: a speed pseudo-measurement of sigma 0.5 m/s made this new track
    # overconfident on a wrong velocity (now 2 m/s: it bounds the speed without certainty)
    run = clean_run(7103, "curved")
    check(replay(run, edited(run)), start_within_s=3.0, case="clean_run(7103, 'curved')")


def test_divergence_ranges_0_never_reinitialises_on_refused_ranges():
    run, cols = early_outlier(939, "straight", 0, 200.0)  # the paper's rule refuses the true ranges here
    r = replay(run, cols, OLD_RULE)
    assert r.tracker.counters.get("range_outliers", 0) > 0
    assert r.tracker.counters.get("reinit_divergence", 0) == 0, r.summary()


@pytest.mark.parametrize("n_ranges", [3, 4, 8])
def test_a_range_bias_after_a_gap_is_left_within_4_true_ranges(n_ranges):
    # n ranges 40 m short right after a 7 s gap (a stale relay): two agreeing ranges after an
    # outage are taken for the truth, and the track follows them (a known limit: more than 5 s
    # above 5 sigma); the divergence monitor leaves them within 4 true ranges of their end
    run, cols = burst_after_gap(0, "straight", 20.0, 7.1, [-40.0] * n_ranges)
    r = replay(run, cols)
    end_s = 27.1 + n_ranges  # the first true range after the burst
    reinit = [e.t_s for e in r.ests if e.event and "run away" in e.event]
    assert reinit and end_s <= reinit[0] <= end_s + 5.0, r.summary()
    k = int(round(reinit[0] / DT_S))
    assert np.nanmax(r.err_m[k + 20 : k + 100]) < 15 and r.err_m[-1] < 10, r.summary()


# ============================================================================ regressions
@pytest.mark.parametrize("seed", [3, 21, 40])
def test_a_bearing_burst_over_the_first_ranges_after_a_gap_does_not_roll_them_back(seed):
    # regression (held-out harsh log): the first range after an outage is provisional; the next
    # ranges were true but came with outlier bearings, and comparing their conversions (not
    # their ranges) rolled each back in turn, until the track's range sigma let a +50 m outlier
    # in as "provisional" just before the next outage
    run, cols = burst_after_gap(seed, "straight", 60.0, 10.0, [0.0, 0.0, 0.0, 50.0], yaw_deg=5.0,
                                yaw_delay_s=0.5, yaw_s=2.0)
    r = replay(run, cols)
    assert r.tracker.counters.get("range_rolled_back", 0) == 0, r.summary()
    assert r.tracker.counters.get("range_outliers", 0) >= 1, r.summary()  # the +50 m range refused
    after = (cols["t"] >= 70.0) & (cols["t"] < 80.0)
    assert np.nanmax(r.err_m[after]) < 20.0, r.summary()


def harsh_far_log(seed: int, k: int) -> SimulatedRun:
    """The ``k``-th log of ``auslun bench estimate --family harsh-far --seed SEED``."""
    from auslun_core.cli.bench.estimation import simulate_runs

    return simulate_runs(seed, k + 1, family="harsh-far")[k]


def test_a_young_track_dragged_sideways_by_a_burst_restarts_on_the_bearings_it_refuses():
    # regression (harsh-far seed 33, log 17): a track 4 s old, its velocity still near the
    # prior, fused a burst of outlier bearings (its P was wide), ran sideways at 10 m/s and,
    # confirmed, refused the true bearings for 7 s while its ranges still agreed
    run = harsh_far_log(33, 17)
    r = replay(run, run.columns)
    restarts = [e for e in r.ests if e.event and "consistent bearings the confirmed track refused" in e.event]
    assert len(restarts) == 1 and restarts[0].t_s < 10.0, r.summary()
    assert r.over_s <= 3.0, r.summary()
    # without the restart of a confirmed track it waits for a ranged frame (the check can fail)
    off = replay(run, run.columns, TrackerParams(confirmed_bearing_reinit=10_000))
    assert off.over_s > 5.0, off.summary()


def test_a_large_range_outlier_first_after_an_outage_is_held_back():
    # regression (harsh-far seed 36, log 12): 13 s without a range, then a range 125 m short
    # (3 predicted sigmas): fused provisionally it moved the track 125 m until the next range
    run = harsh_far_log(36, 12)
    r = replay(run, run.columns)
    assert r.tracker.counters.get("range_held_back", 0) >= 1, r.summary()
    assert np.nanmax(r.err_m) < 60.0, r.summary()
    assert r.over_s <= 1.0, r.summary()
