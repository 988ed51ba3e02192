"""bench's "analyse" workload: instances/s of measures.table.analyse, every per-instance column
of a grid row, on a synthetic batch like a Fig. 7 grid's (310 chaos steps, 12 elements): swings
of periods 2-60 along any axis, rotations both ways, a swing that turns or breaks into noise
half way, chaos (the logistic map), noise and a body at rest, each with its own amplitude and a
little noise; the elements' outputs are in 1-12 synchronised clusters. Three rows per batch size:
the whole analysis (the rhythm and the Lyapunov estimates on the JAX device, the rest on the
host's cores beside them), the device's measures alone (measures.table.device_start, waited
for) and the host's columns alone given the device's rhythm (measures.table.host_columns)."""

import time
import types

import numpy as np

KINDS = ("swing", "rotation", "turn", "break", "chaos", "noise", "still")


def synthetic_batch(B, n_steps=310, n_elements=12, seed=0):
    """A batched Trace-like namespace (xy, u_out, lyap_true, diverged) of B runs of mixed kinds."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps)
    kind = rng.integers(0, len(KINDS), B)
    period = rng.uniform(2.0, 60.0, B)[:, None]
    phase = rng.uniform(0, 2 * np.pi, B)[:, None]
    amp = rng.uniform(0.01, 0.3, B)[:, None]
    ang = rng.uniform(0, np.pi, (B, 2))
    s = np.sin(2 * np.pi * t / period + phase)
    c = np.cos(2 * np.pi * t / period + phase)
    turn_at = rng.integers(60, n_steps - 60, B)[:, None]
    ang_t = np.where(t < turn_at, ang[:, :1], ang[:, 1:])
    swing = np.stack([s * np.cos(ang_t), s * np.sin(ang_t)], -1)
    sense = rng.choice([-1.0, 1.0], B)[:, None]
    rotation = np.stack([c, sense * s], -1)
    x = rng.uniform(0.1, 0.9, (B, 2))
    chaos = np.empty((B, n_steps, 2))
    for i in range(n_steps):                         # the logistic map x -> 1 - a x^2, a = 1.9
        x = 1 - 1.9 * x * x
        chaos[:, i] = x
    noise = rng.normal(size=(B, n_steps, 2))
    fixed = np.where(t[:, None] < turn_at[..., None], swing, noise)
    pick = [np.where((kind == KINDS.index(k))[:, None, None], v, 0.0)
            for k, v in (("swing", np.stack([s * np.cos(ang[:, :1]), s * np.sin(ang[:, :1])], -1)),
                         ("rotation", rotation), ("turn", swing), ("break", fixed), ("chaos", chaos), ("noise", noise))]
    xy = amp[..., None] * (sum(pick) + 0.01 * rng.normal(size=(B, n_steps, 2)))
    xy[kind == KINDS.index("still")] = 1e-10 * rng.normal(size=(int((kind == KINDS.index("still")).sum()), n_steps, 2))
    groups = rng.integers(1, n_elements + 1, B)
    member = rng.integers(0, n_elements, (B, n_elements)) % groups[:, None]     # element -> cluster
    u_cluster = rng.uniform(-1, 1, (B, 50, n_elements))
    u_out = np.take_along_axis(u_cluster, np.broadcast_to(member[:, None, :], u_cluster.shape), axis=-1)
    return types.SimpleNamespace(xy=xy, u_out=u_out, lyap_true=rng.normal(0, 0.1, B), diverged=np.zeros(B, bool))


def bench_analyse(batch_sizes, repeats=2, tc=0.21):
    """Rows (without device and memory, which bench adds) of the analyse workload."""
    from cmsweep.measures import table
    from cmsweep.measures.batch import ready, threads

    rows = []
    for B in batch_sizes:
        trace = synthetic_batch(B)
        bad = np.zeros(B, bool)
        t = time.perf_counter()
        table.analyse(trace, tc)             # compiles the Lyapunov estimator for this shape
        first = time.perf_counter() - t
        whole = min(_timed(lambda: table.analyse(trace, tc)) for _ in range(repeats))
        device = min(_timed(lambda: [f() for f in table.device_start(trace.xy) if f is not None])
                     for _ in range(repeats))
        # the host's share: its columns given the device's rhythm, as analyse runs them
        windows, late, _ = table.device_start(trace.xy)
        window_rhythm, late_rhythm = (ready(windows()) if windows else None), ready(late())
        host = min(_timed(lambda: table.host_columns(trace.xy, trace.u_out, bad, tc, window_rhythm, late_rhythm))
                   for _ in range(repeats))
        for label, wall, compile_s, backend in (
                ("analyse", whole, max(first - whole, 0.0), f"numpy, {threads()} threads + jax"),
                ("analyse device", device, 0.0, "jax"),
                ("analyse host", host, 0.0, f"numpy, {threads()} threads")):
            rows.append({"workload": label, "backend": backend, "batch": B, "wall_s": wall, "compile_s": compile_s,
                         "rate": B / wall, "unit": "instances/s", "threads": threads()})
    return rows


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t
