import numpy as np
import pytest

from cmsweep.measures.clusters import count_clusters, iterate, phase


def test_count_clusters_on_constructed_groups():
    t = np.linspace(0, 1, 50)
    groups = [np.sin(5 * t), np.cos(3 * t), t]
    u = np.stack([groups[i % 3] + 1e-5 * i for i in range(12)], axis=1)   # 3 groups within tol
    assert count_clusters(u, last=50, tol=1e-3) == 3
    assert count_clusters(u, last=50, tol=1e-7) == 12


@pytest.mark.parametrize("a", [1.6, 2.0])
def test_gcm_coherent_beyond_linear_stability(a):
    lam0 = {1.6: 0.370, 2.0: np.log(2)}[a]
    eps_c = 1 - np.exp(-lam0)
    for eps in (eps_c + 0.05, eps_c + 0.15):
        counts = [count_clusters(iterate("gcm", a, eps, 12, s)) for s in range(4)]
        assert phase(counts, 12) == "coherent"


def test_gcm_clusters_fall_with_coupling():
    mean = [np.mean([count_clusters(iterate("gcm", 2.0, eps, 12, s)) for s in range(4)])
            for eps in (0.0, 0.1, 0.3, 0.6)]
    assert mean[0] == 12 and mean[-1] == 1
    assert mean[2] < mean[0]
    assert phase([12, 12, 12], 12) == "turbulent" and phase([2, 12], 12) == "partially ordered"


def test_single_linkage_joins_a_chain_and_phase_bands():
    """A ~ B and B ~ C within tol, A and C not: one cluster (single linkage), as documented."""
    base = np.zeros((50, 3))
    base[:, 1] += 0.8e-3
    base[:, 2] += 1.6e-3
    assert count_clusters(base, tol=1e-3) == 1
    assert count_clusters(base, tol=0.5e-3) == 3
    assert phase([2, 3, 2], 12) == "ordered" and phase([1, 1], 12) == "coherent"
    assert phase([3, 4], 12) == "partially ordered"          # 4 > N/4 = 3 in one IC


def test_cml_ring_never_synchronises_but_freezes_into_patterns():
    """Linear stability: on a ring of N = 12 the slowest transverse mode of the synchronous state
    has multiplier (1 - eps (1 - cos(2 pi / 12))) e^lambda0 > 1 for every eps <= 1 when lambda0 >
    0.13, so the CML, unlike the GCM, never becomes one cluster at a = 1.7 or 2; between free chaos
    (eps = 0: 12 clusters) and that limit it can freeze into a few-cluster pattern."""
    for a, lam0 in ((1.7, 0.435), (2.0, np.log(2))):     # REFERENCE.md exponents
        assert (1 - 1.0 * (1 - np.cos(2 * np.pi / 12))) * np.exp(lam0) > 1
        for eps in (0.2, 0.4, 0.6, 0.8):
            assert all(count_clusters(iterate("cml", a, eps, 12, s)) > 1 for s in range(3))
    assert [count_clusters(iterate("cml", 1.7, 0.0, 12, s)) for s in range(3)] == [12, 12, 12]
    assert min(count_clusters(iterate("cml", 1.7, eps, 12, 0)) for eps in (0.3, 0.4, 0.5)) < 12
    assert count_clusters(iterate("gcm", 2.0, 0.6, 12, 0)) == 1
