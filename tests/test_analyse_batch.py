"""The batched analysis (measures.batch): a run's columns do not depend on the batch around it,
the chunk size or the number of threads; one run through judge / patterns is the batch code
with a batch of one."""

import numpy as np

from cmsweep.measures import batch, clusters, order, table
from cmsweep.reports.bench_analyse import synthetic_batch

TC = 0.21


def _host(trace):
    bad = np.zeros(len(trace.xy), bool)
    return batch.map_runs(lambda *c: table._host_columns(*c, TC), [trace.xy, trace.u_out, bad])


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
