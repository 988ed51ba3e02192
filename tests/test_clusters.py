import numpy as np
import pytest

from cmsweep.clusters import count_clusters, iterate, phase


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
