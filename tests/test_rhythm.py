"""Rhythm (rhythm.py) and Table 2 classes (order.py) on signals of known kind: periodic swings of
any period from 2 to 60 chaos steps, integer or not, in 1 % noise are rhythmic with their period;
chaos, noise and drift are not; the class follows Table 2's words."""

import numpy as np
import pytest

from cmsweep.measures.order import classify, describe_batch, run_patterns, window_features
from cmsweep.measures.rhythm import HOP, MAX_LAG, RHYTHMIC, WINDOW, rhythm_onset, rhythm_peak, rhythm_windows, rhythmicity
from conftest import logistic_series

T = 310
TC = 0.21
RNG = np.random.default_rng(7)


def swing(period, angle=0.3, amp=0.1, phase=0.4, noise=0.01, n=T):
    """A straight swing of `period` chaos steps along `angle` (rad), with Gaussian noise of
    `noise` times the amplitude on both axes."""
    s = amp * np.sin(2 * np.pi * np.arange(n) / period + phase)
    xy = np.stack([s * np.cos(angle), s * np.sin(angle)], axis=-1)
    return xy + noise * amp * RNG.normal(size=xy.shape)


def chaos(n=T, amp=0.1):
    """Two independent chaotic logistic series (a = 1.7 and 1.9) as x and y."""
    return amp * np.stack([logistic_series(1.7, n, x0=0.3), logistic_series(1.9, n, x0=0.1)], axis=-1)


@pytest.mark.parametrize("period", [2, 3, 3.3, 4.5, 5.5, 6.5, 7.5, 9, 12, 18, 24, 40, 60])
def test_swings_of_any_period_are_class_a_with_their_period(period):
    xy = swing(period)
    d = describe_batch(xy[None], TC)
    assert d["order_class"][0] == "A" and d["order_onset_s"][0] == pytest.approx(10 * TC)
    assert d["period_steps"][0] == pytest.approx(period, rel=0.03)
    assert d["n_switches"][0] == 0 and d["n_patterns"][0] == 1
    r, p = rhythm_peak(xy)
    assert r >= RHYTHMIC and p == pytest.approx(period, rel=0.03)


@pytest.mark.parametrize("angle", [0.0, 0.3, np.pi / 2])
def test_the_axis_of_a_swing_and_a_still_axis(angle):
    """angle 0 and pi/2 leave one axis exactly still, which must weigh nothing."""
    d = describe_batch(swing(5, angle, noise=0.0)[None], TC)
    assert d["order_class"][0] == "A"
    assert d["axis_deg"][0] == pytest.approx(np.degrees(angle) % 180, abs=1.0)
    assert d["rotation"][0] == 0


def test_rotation_and_its_sense():
    t = np.arange(T)
    circle = 0.1 * np.stack([np.cos(2 * np.pi * t / 7), np.sin(2 * np.pi * t / 7)], axis=-1)
    for xy, sense in ((circle, 1), (circle[:, ::-1], -1)):
        d = describe_batch(xy[None], TC)
        assert d["order_class"][0] == "A" and d["rotation"][0] == sense and np.isnan(d["axis_deg"][0])
        assert d["period_steps"][0] == pytest.approx(7, rel=0.03)


def test_chaos_noise_and_drift_are_class_c():
    t = np.arange(T)
    ramp = np.stack([t * 1e-3, t * 5e-4], axis=-1)
    walk = np.cumsum(RNG.normal(size=(T, 2)), axis=0)
    noise = RNG.normal(size=(T, 2))
    for xy in (chaos(), ramp, walk, noise):
        assert classify(xy, TC) == ("C", pytest.approx(np.nan, nan_ok=True))
        _, r, _ = rhythm_windows(xy)
        assert np.nanmax(r) < RHYTHMIC
    # an oscillation riding on a small drift is still rhythmic
    assert rhythmicity(swing(3) + ramp * 0.1) >= RHYTHMIC


def test_the_bare_logistic_map_is_not_rhythmic():
    """a = 1.7 (one-band chaos): its chance near-recurrences stay below the threshold."""
    c = logistic_series(1.7, n=T + 1)
    xy = 0.1 * np.stack([c[1:], c[:-1]], axis=1)
    assert classify(xy, TC)[0] == "C" and rhythmicity(xy) < RHYTHMIC


def test_chaos_then_a_lasting_rhythm_is_a_with_its_onset():
    xy = np.concatenate([chaos()[:100], swing(5)[100:]])
    cls, onset = classify(xy, TC)
    assert cls == "A" and 90 * TC <= onset <= 110 * TC


def test_rhythm_chaos_and_another_rhythm_is_b():
    xy = np.concatenate([swing(5)[:100], chaos()[100:200], swing(8, angle=1.5)[200:]])
    d = describe_batch(xy[None], TC)
    assert d["order_class"][0] == "B" and d["order_onset_s"][0] == pytest.approx(10 * TC)
    assert d["n_patterns"][0] == 2 and d["n_switches"][0] == 1


def test_rhythm_that_breaks_into_disorder_is_b_and_the_same_pattern_again_is_no_switch():
    breaks = np.concatenate([swing(5)[:150], chaos()[150:]])
    again = np.concatenate([swing(5)[:100], chaos()[100:180], swing(5)[180:]])
    for xy in (breaks, again):
        d = describe_batch(xy[None], TC)
        assert d["order_class"][0] == "B" and d["n_switches"][0] == 0 and d["n_patterns"][0] == 1
    assert len(run_patterns(again[None])[0]) == 2              # two stretches of the one pattern


def test_a_swing_that_turns_by_90_degrees_half_way_is_b_with_one_switch():
    xy = np.concatenate([swing(5)[:155], swing(5, angle=0.3 + np.pi / 2)[155:]])
    d = describe_batch(xy[None], TC)
    assert d["order_class"][0] == "B" and d["n_switches"][0] == 1 and d["n_patterns"][0] == 2
    first, second = run_patterns(xy[None])[0]        # each ends or starts within a window of the turn
    assert 155 - WINDOW <= first.end <= 155 + HOP and 155 - HOP <= second.start <= 155 + WINDOW
    assert d["mean_dwell_s"][0] == pytest.approx(np.mean([first.steps, second.steps]) * TC)


def test_a_rhythm_seen_only_at_the_very_end_is_not_lasting():
    """Rule.min_lasting (60 steps) of rhythm to the end make A; 50 are a rhythm that appears (B)."""
    assert classify(np.concatenate([chaos()[:250], swing(4)[250:]]), TC) == ("A", pytest.approx(250 * TC))
    assert classify(np.concatenate([chaos()[:260], swing(4)[260:]]), TC)[0] == "B"


def test_rhythm_onset_finds_where_a_lasting_swing_starts():
    xy = np.concatenate([0.1 * RNG.normal(size=(100, 2)), swing(3)[100:]])
    assert 90 <= rhythm_onset(xy) <= 110
    assert rhythm_onset(swing(3)) == 10
    assert rhythm_onset(0.1 * RNG.normal(size=(T, 2))) == -1


def test_windows_see_periods_up_to_the_maximal_lag_at_both_ends():
    """A window is compared with the block MAX_LAG steps later or earlier, whichever the run holds:
    every window of a period-60 swing, the first and the last included, is rhythmic."""
    f = window_features(swing(MAX_LAG))
    assert np.all(f.rhythmicity >= RHYTHMIC) and np.allclose(f.period, MAX_LAG, rtol=0.03)


def test_a_body_at_rest_is_still_not_rhythmic():
    """The rounding residue of a resting body (1e-10 m) recurs in its own way: it is below the
    motion floor, so neither rhythmic nor a class; the row says `still`."""
    from cmsweep.measures.table import analyse
    from cmsweep.model.trace import Trace

    residue = 1e-10 * swing(3, noise=0.0)
    assert np.isnan(rhythmicity(residue)) and classify(residue, TC)[0] == "C"
    xy = np.stack([swing(3), residue, swing(3) * 1e-3])           # moving, at rest, a 0.1 mm swing
    B = len(xy)
    trace = Trace(xy=xy, u_out=np.random.default_rng(0).uniform(-1, 1, (B, T, 12)),
                  contact=np.zeros((B, T), np.int32), diverged=np.zeros(B, bool), lyap_true=np.zeros(B))
    cols = analyse(trace, TC)
    assert cols["still"].tolist() == [False, True, True]
    assert cols["order_class"].tolist() == ["A", "C", "A"]      # a small swing is still a rhythm


def test_float32_rhythm_agrees_with_the_float64_reference():
    """The engine's JAX float32 rhythm (block differences) against NumPy float64 (prefix sums, by
    another route: tests/rhythm_reference.py) on swings, rotations, turns, breaks, chaos, noise and
    resting bodies, and on a swing of 1 mm riding 5 m from the origin after a walk: the same
    verdicts and periods, the rhythmicity to float32's precision."""
    import rhythm_reference as ref
    from cmsweep.reports.bench_analyse import synthetic_batch
    xy = synthetic_batch(256, seed=3).xy
    walk = 5.0 + np.linspace(0, 1, T)[:, None] * np.array([1.0, 0.5]) * (np.arange(T) < 100)[:, None]
    xy = np.concatenate([xy, (walk + 0.01 * swing(7.3))[None]])
    for new, old in ((rhythm_windows(xy), ref.rhythm_windows(xy)), ((None,) + rhythm_peak(xy, 150), (None,) + ref.rhythm_peak(xy, 150))):
        (r1, p1), (r2, p2) = new[1:], old[1:]
        np.testing.assert_array_equal(np.isnan(r1), np.isnan(r2))
        np.testing.assert_allclose(r1, r2, atol=2e-5, equal_nan=True)
        np.testing.assert_array_equal(r1 >= RHYTHMIC, r2 >= RHYTHMIC)
        np.testing.assert_allclose(p1, p2, rtol=1e-4, equal_nan=True)
    assert rhythm_peak(xy[-1], 150)[1] == pytest.approx(7.3, rel=0.03)   # the walker's swing is found
