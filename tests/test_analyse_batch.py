"""The batched analysis (measures.batch): a run's columns do not depend on the batch around it,
the chunk size or the number of threads; one run through judge / patterns is the batch code
with a batch of one."""

import numpy as np
import pytest

from cmsweep.measures import batch, clusters, order, table
from cmsweep.reports.bench_analyse import synthetic_batch

TC = 0.21


def _host(trace):
    """The host's columns in chunks, given the rhythm of the whole batch as analyse computes it
    once on the JAX device (whose float32 sums depend on the batch's compiled shape)."""
    bad = np.zeros(len(trace.xy), bool)
    windows, late, _ = table.device_start(trace.xy)
    return table.host_columns(trace.xy, trace.u_out, bad, TC, batch.ready(windows()), batch.ready(late()))


def _equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


def test_columns_do_not_depend_on_chunks_or_threads(monkeypatch):
    trace = synthetic_batch(150, seed=3)
    want = _host(trace)
    assert set(want["order_class"]) == {"A", "B", "C"} and len(set(want["n_clusters"])) > 5
    monkeypatch.setenv("CMSWEEP_ANALYSE_THREADS", "1")
    _equal(_host(trace), want)
    monkeypatch.setenv("CMSWEEP_ANALYSE_THREADS", "2")
    monkeypatch.setattr(batch, "CHUNK", 7)
    _equal(_host(trace), want)


def test_worker_processes_give_the_threads_columns(monkeypatch):
    """The host's columns on two worker processes (the batch through shared memory, each chunk's
    rhythm by pickle) are the threads' to the bit, and the shared-memory folder is removed."""
    import glob
    trace = synthetic_batch(60, seed=6)
    monkeypatch.setenv("CMSWEEP_ANALYSE_THREADS", "2")
    monkeypatch.setattr(batch, "CHUNK", 16)
    monkeypatch.setenv("CMSWEEP_ANALYSE_WORKERS", "threads")
    want = _host(trace)
    before = set(glob.glob("/dev/shm/cmsweep-runs-*"))
    monkeypatch.setenv("CMSWEEP_ANALYSE_WORKERS", "processes")
    assert batch.workers() == "processes"
    table.start_host_workers()                # as a sweep does before its chunk simulates
    _equal(_host(trace), want)
    from cmsweep import processes
    assert (2, 0) in processes._KEPT and set(glob.glob("/dev/shm/cmsweep-runs-*")) == before
    monkeypatch.setenv("CMSWEEP_ANALYSE_WORKERS", "fibres")
    with pytest.raises(ValueError, match="threads or processes"):
        batch.workers()


def test_one_run_is_a_batch_of_one():
    trace = synthetic_batch(40, seed=4)
    cols = order.describe_batch(trace.xy, TC)
    pats = order.run_patterns(trace.xy)
    for b in range(0, 40, 3):
        j = table.judge(trace.xy[b], TC)
        assert j["class"] == cols["order_class"][b] and j["switches"] == cols["n_switches"][b]
        assert repr(order.patterns(order._instance(order.window_features(trace.xy), b))) == repr(pats[b])   # NaN axes
        assert order.order_of(pats[b], TC)[0] == cols["order_class"][b]
        assert clusters.count_clusters(trace.u_out[b]) == clusters.count_clusters(trace.u_out)[b]


def test_the_bench_rows_split_analyse_into_its_device_and_host_parts():
    """bench's analyse rows time the whole analysis, the device's measures alone and the host's
    columns given the device's rhythm; that host part is the work analyse does on the host: its
    columns are analyse's."""
    from cmsweep.reports.bench_analyse import bench_analyse
    trace = synthetic_batch(24, seed=5)
    bad = np.zeros(24, bool)
    windows, late, _ = table.device_start(trace.xy)
    host = table.host_columns(trace.xy, trace.u_out, bad, TC, windows, late)
    whole = table.analyse(trace, TC)
    _equal({k: whole[k] for k in host if k in whole}, {k: host[k] for k in host if k in whole})
    assert {"order_class", "rhythmicity", "n_clusters"} <= set(host) & set(whole)
    rows = bench_analyse([24], repeats=1)
    assert [r["workload"] for r in rows] == ["analyse", "analyse device", "analyse host"]
    assert all(r["batch"] == 24 and r["wall_s"] > 0 for r in rows)


def test_a_chunked_waiter_gives_any_rows_as_the_whole_does():
    """start_in_chunks' waiter: a slice of the runs, within a chunk, across chunk edges, at the
    padded end or empty, is that slice of the joined result."""
    import jax
    run = jax.jit(lambda x: (x * 2.0, x.sum(axis=1)))
    values = np.arange(13 * 3, dtype=np.float32).reshape(13, 3)
    wait = batch.start_in_chunks(run, values, 5)
    whole = wait()
    assert whole[0].shape == (13, 3) and whole[1].shape == (13,)
    for lo, hi in ((0, 13), (1, 4), (3, 11), (10, 13), (12, 13), (13, 13), (0, 0)):
        for got, want in zip(wait(slice(lo, hi)), whole):
            np.testing.assert_array_equal(got, want[lo:hi])
    np.testing.assert_array_equal(batch.ready(whole)(slice(2, 6))[1], whole[1][2:6])
