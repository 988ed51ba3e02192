"""Rhythmicity (rhythm.py): periodic swings of any direction score near 1 up to the estimator's
stated ceiling, drift and noise do not, and a motionless axis does not poison the other."""

import numpy as np
import pytest

from cmsweep.measures.order import classify, window_features
from cmsweep.measures.rhythm import rhythm_onset, rhythmicity
from conftest import logistic_series

T = 310
n = np.arange(T)


def swing(period, angle=0.3, amp=0.1, phase=0.4):
    s = amp * np.sin(2 * np.pi * n / period + phase)
    return np.stack([s * np.cos(angle), s * np.sin(angle)], axis=-1)


@pytest.mark.parametrize("period", [2, 3, 4, 5, 7])
@pytest.mark.parametrize("angle", [0.0, 0.3, np.pi / 2])
def test_periodic_swings_are_rhythmic_along_any_axis(period, angle):
    """angle 0 and pi/2 leave one axis exactly still, which must weigh nothing."""
    xy = swing(period, angle)
    assert rhythmicity(xy) > 0.9
    assert classify(xy, 0.21) == ("A", pytest.approx(10 * 0.21))
    assert set(window_features(xy).period.tolist()) == {period}


def test_the_biased_ceiling_is_as_documented():
    """A period-P swing scores about (T - P) / T in a T-step window: 40-step windows admit
    periods up to 7, the 160 late steps up to 31."""
    for period in (4, 8, 10, 16):
        r = window_features(swing(period)).rhythmicity
        assert np.median(r) == pytest.approx((40 - period) / 40, abs=0.03)
    assert classify(swing(10), 0.21)[0] == "C"
    assert rhythmicity(swing(20)) == pytest.approx((160 - 20) / 160, abs=0.03)


def test_drift_and_noise_are_not_rhythm():
    rng = np.random.default_rng(0)
    ramp = np.stack([n * 1e-3, n * 5e-4], axis=-1)
    walk = np.cumsum(rng.normal(size=(T, 2)), axis=0)
    noise = rng.normal(size=(T, 2))
    for xy in (ramp, walk):
        assert rhythmicity(xy) < 0.1 and np.nanmax(window_features(xy).rhythmicity) < 0.1
        assert classify(xy, 0.21)[0] == "C"
    assert rhythmicity(noise) < 0.4 and classify(noise, 0.21)[0] == "C"
    # an oscillation riding on a small drift is still rhythmic
    assert rhythmicity(swing(3) + ramp * 0.1) > 0.9


def test_logistic_map_scores_about_one_half_and_still_is_nan():
    chaos = logistic_series(1.6, n=T + 1, skip=699 - T)
    xy = np.stack([chaos[1:], chaos[:-1]], axis=1)
    assert 0.4 < rhythmicity(xy) < 0.65
    assert np.isnan(rhythmicity(np.zeros((T, 2))))


def test_rhythm_onset_finds_where_a_lasting_swing_starts():
    rng = np.random.default_rng(2)
    xy = np.concatenate([0.1 * rng.normal(size=(100, 2)), swing(3)[100:]])
    assert 100 <= rhythm_onset(xy) <= 130
    assert rhythm_onset(swing(3)) == 10
    assert rhythm_onset(0.1 * rng.normal(size=(T, 2))) == -1


def test_a_body_at_rest_is_still_not_rhythmic():
    """The rounding residue of a resting body (1e-10 m) has an autocorrelation of its own: it is
    below the motion floor, so neither rhythmic nor a class; the row says `still`."""
    from cmsweep.measures.table import analyse
    from cmsweep.model.trace import Trace

    residue = 1e-10 * swing(3)
    assert np.isnan(rhythmicity(residue)) and classify(residue, 0.21)[0] == "C"
    xy = np.stack([swing(3), residue, swing(3) * 1e-3])           # moving, at rest, a 0.2 mm swing
    B = len(xy)
    trace = Trace(xy=xy, u_out=np.random.default_rng(0).uniform(-1, 1, (B, T, 12)),
                  contact=np.zeros((B, T), np.int32), diverged=np.zeros(B, bool), lyap_true=np.zeros(B))
    cols = analyse(trace, 0.21)
    assert cols["still"].tolist() == [False, True, True]
    assert cols["order_class"].tolist() == ["A", "C", "A"]      # a small swing is still a rhythm
