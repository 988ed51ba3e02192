"""Synchronised clusters of chaos elements, and Kaneko's GCM / CML run on their own.

A cluster is a group of elements whose values over the last `last` steps agree within `tol`
(single linkage), as in the cluster plots of Figs 3-4 and Kaneko's GCM: N clusters means no
synchronisation, 1 means all elements in step. The pure GCM (2) and CML (1) iterations let the
chaos core be checked against Kaneko's phases: coherent (1 cluster), ordered (few clusters),
partially ordered (few- and many-cluster states depending on the initial condition), turbulent
(about N clusters).
"""

import numpy as np

from cmsweep.model import chaos_np

def count_clusters(u_out, last=50, tol=1e-3):
    """Number of groups of elements whose u_out over the last `last` steps agree within tol.

    u_out: (n_steps, N). Elements are grouped by single linkage on the max-abs difference of
    their recent trajectories: N clusters means no synchronisation, 1 means all in step.
    """
    traj = np.asarray(u_out, dtype=np.float64)[-last:].T  # (N, last)
    n = traj.shape[0]
    dist = np.abs(traj[:, None, :] - traj[None, :, :]).max(axis=-1)
    label = np.arange(n)
    for i in range(n):          # union-find by relabelling: N is small (12-48)
        for j in range(i + 1, n):
            if dist[i, j] <= tol and label[i] != label[j]:
                label[label == label[j]] = label[i]
    return len(np.unique(label))


def iterate(kind, a, eps, n, seed, steps=2000, last=50, init=(0.0, 1.0)):
    """Run the pure GCM or CML in float64 from x ~ U(init) and return the last `last` states
    (last, n). Uniform (0, 1) by default, as the paper's elements start."""
    step = {"gcm": chaos_np.gcm_step, "cml": chaos_np.cml_step}[kind]
    x = np.random.default_rng(seed).uniform(*init, n)
    out = np.empty((last, n))
    for t in range(steps):
        x = step(x, a, eps)
        if t >= steps - last:
            out[t - (steps - last)] = x
    return out


# Cluster-count bands of the phases for one initial condition; over several initial conditions
# a mix of "few" and "many" is Kaneko's partially ordered phase.
FEW = 0.25   # up to N/4 clusters: ordered


def phase(cluster_counts, n):
    """Kaneko's phase from the cluster counts of several initial conditions of one (a, eps)."""
    counts = np.asarray(cluster_counts)
    if np.all(counts == 1):
        return "coherent"
    few = counts <= max(1, int(FEW * n))
    if np.all(few):
        return "ordered"
    if np.any(few):
        return "partially ordered"
    return "turbulent"
