"""Synchronised clusters of chaos elements, and Kaneko's GCM / CML run on their own.

A cluster is a group of elements whose values over the last `last` steps agree within `tol`
(single linkage), as in the cluster plots of Figs 3-4 and Kaneko's GCM: N clusters means no
synchronisation, 1 means all elements in step. The pure GCM (2) and CML (1) iterations let the
chaos core be checked against Kaneko's phases: coherent (1 cluster), ordered (few clusters),
partially ordered (few- and many-cluster states depending on the initial condition), turbulent
(about N clusters).
"""

import numpy as np

from cmsweep.measures.batch import map_runs
from cmsweep.model import chaos_np


def count_clusters(u_out, last=50, tol=1e-3):
    """Number of groups of elements whose u_out over the last `last` steps agree within tol.

    u_out: (n_steps, N), or a batch (..., n_steps, N) (then an array of counts). Elements are
    grouped by single linkage on the max-abs difference of their recent trajectories: N clusters
    means no synchronisation, 1 means all in step.
    """
    u = np.asarray(u_out, dtype=np.float64)
    flat = u.reshape(-1, *u.shape[-2:])
    (counts,) = map_runs(lambda c: (_count(c, last, tol),), [flat])
    return int(counts[0]) if u.ndim == 2 else counts.reshape(u.shape[:-2])


def _count(u, last, tol):
    traj = np.ascontiguousarray(np.swapaxes(u[:, -last:], 1, 2))            # (b, N, last): the max runs
    dist = np.abs(traj[:, :, None, :] - traj[:, None, :, :]).max(axis=-1)   # along memory; (b, N, N)
    return components(dist <= tol)[1]


def components(linked):
    """Connected components of graphs given by boolean adjacency (b, N, N) (each node linked to
    itself): (labels (b, N), the smallest node of each node's component; counts (b,))."""
    b, n = linked.shape[:2]
    linked = linked | np.eye(n, dtype=bool)
    label = np.broadcast_to(np.arange(n), (b, n))
    while True:                 # each node takes its neighbours' smallest label, to a fixed point
        new = np.where(linked, label[:, None, :], n).min(axis=-1)
        if np.array_equal(new, label):
            return label, (label == np.arange(n)).sum(axis=-1)
        label = new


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
