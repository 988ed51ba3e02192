"""Orderliness classes on synthetic signals and on the paper's runs; the paper's measure."""

import numpy as np
import pytest

from cmsweep.reports.behaviour import traces
from cmsweep.measures.order import classify, paper_measure
from conftest import logistic_series

TC = 0.21


def linear(angle, n=310, period=4.0, amp=0.1):
    s = amp * np.cos(2 * np.pi * np.arange(n) / period)
    return np.stack([s * np.cos(angle), s * np.sin(angle)], axis=1)


def test_synthetic_classes():
    rng = np.random.default_rng(0)
    steady = linear(0.3)
    switch = np.concatenate([linear(0.3)[:150], linear(1.6)[150:]])
    breaks = np.concatenate([linear(0.3)[:150], 0.1 * rng.normal(size=(160, 2))])
    late = np.concatenate([0.1 * rng.normal(size=(100, 2)), linear(0.8)[100:]])
    assert classify(steady, TC) == ("A", pytest.approx(10 * TC))
    assert classify(switch, TC)[0] == "B"
    assert classify(breaks, TC)[0] == "B"
    cls, onset = classify(late, TC)
    assert cls == "A" and 100 * TC <= onset <= 130 * TC
    assert classify(rng.normal(size=(310, 2)), TC) == ("C", pytest.approx(np.nan, nan_ok=True))
    chaos = logistic_series(1.6, n=311, skip=389)
    assert classify(np.stack([chaos[1:], chaos[:-1]], axis=1), TC)[0] == "C"


def test_paper_runs_classified_as_the_paper_describes(body):
    from cmsweep.engine import simulate
    from cmsweep.model.params import Setup
    from conftest import preset_params

    fig3 = [classify(t.xy, TC)[0] for t in traces("fig3", range(6), "reference")]
    # Fig. 4 on the MJCF as written: the committed body's choices (searched before the joint had
    # its cone) leave the tension loop chaotic in all of these seeds
    setup4 = Setup("muscle_joint", "A", "tension", 310)
    fig4 = [classify(simulate(body, setup4, preset_params("fig4", s, body), "reference").xy, TC) for s in range(10)]
    fig5 = [classify(t.xy, TC) for t in traces("fig5", range(6), "reference")]
    assert fig3 == ["C"] * 6                                   # no feedback: chaotic
    # tension: where order comes, it comes after a chaotic start (Fig. 4's "initial several steps");
    # measured in 6 of these 10, onsets 8.4-52.5 s
    a4 = [o for c, o in fig4 if c == "A"]
    assert len(a4) >= 3 and min(a4) > 10 * TC
    assert all(c == "A" and o <= 3.0 for c, o in fig5)         # length Type-B: from the start


def test_paper_measure_flags_and_orders():
    rng = np.random.default_rng(1)
    xy = np.stack([linear(0.5, period=2.0), 0.1 * rng.normal(size=(310, 2)), np.full((310, 2), np.nan)])
    m = paper_measure(xy)
    assert list(m["lyap_singular"]) == [True, False, False]
    assert list(m["ordered"]) == [True, True, False]      # noise: lambda_max < 0, "ordered" (misleads)
    assert np.isnan(m["lyap_max"][[0, 2]]).all() and m["lyap_max"][1] < 0


def test_batch_classifier_equals_single_runs():
    from cmsweep.measures.order import classify_batch

    runs = traces("fig4", range(6), "reference")
    xy = np.stack([t.xy for t in runs] + [np.full_like(runs[0].xy, np.nan)])
    cls, onset = classify_batch(xy, TC)
    single = [classify(x, TC) for x in xy]
    assert list(cls) == [c for c, _ in single] and cls[-1] == "C"
    np.testing.assert_allclose(onset, [o for _, o in single], equal_nan=True)


def test_run_shorter_than_one_window_is_class_c_not_an_error():
    """The obstacle claim's recovery time (experiments.claims) classifies the stretch after the
    last collision, which can be shorter than one window (10 + 40 steps): class C, no onset,
    instead of an IndexError."""
    t = np.arange(135)
    xy = np.stack([np.sin(2 * np.pi * t / 6), np.cos(2 * np.pi * t / 6)], axis=-1)
    cls, onset = classify(xy[:45], 0.21)
    assert cls == "C" and np.isnan(onset)
    assert classify(xy, 0.21)[0] == "A"           # long enough: the same rotation is class A


def test_one_singular_series_leaves_the_verdict_to_the_other():
    """x exactly still or periodic (singular fit) must not make a chaotic y ordered."""
    y = logistic_series(1.9, n=310, skip=90)
    still = np.zeros(310)
    period2 = np.tile([0.1, -0.1], 155)
    xy = np.stack([np.stack([still, y], -1), np.stack([period2, y], -1),
                   np.stack([period2, still], -1)])
    m = paper_measure(xy)
    assert list(m["lyap_singular"]) == [True, True, True]
    assert list(m["ordered"]) == [False, False, True]
    assert m["lyap_max"][0] == pytest.approx(m["lyap_y"][0]) and m["lyap_max"][0] > 0.4
    assert np.isnan(m["lyap_max"][2])


def test_the_closed_form_principal_axes_are_eighs():
    """order.principal_axes against np.linalg.eigh on random covariances, thin ones (a swing along
    one line) among them: eigenvalues within 1e-14 of the major one, axes within 1e-10 degrees
    (mod 180); a circle's axis is 0."""
    from cmsweep.measures.order import principal_axes
    rng = np.random.default_rng(7)
    a = rng.normal(size=(5000, 2, 2))
    cov = a @ a.transpose(0, 2, 1)
    cov[:500] = cov[:500] * np.array([[1.0, 1e-6], [1e-6, 1e-12]])
    values, vectors = np.linalg.eigh(cov)
    minor, major, axis = principal_axes(cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1])
    np.testing.assert_allclose(np.stack([minor, major], -1) / values[:, 1:], values / values[:, 1:], rtol=0, atol=1e-14)
    want = np.degrees(np.arctan2(vectors[:, 1, 1], vectors[:, 0, 1])) % 180
    gap = np.abs(axis - want) % 180
    assert np.minimum(gap, 180 - gap).max() < 1e-10
    assert principal_axes(np.array(0.3), np.array(0.0), np.array(0.3))[2] == 0.0
