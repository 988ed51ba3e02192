"""Why analyse's host share does not shrink with the cores: bench's synthetic batch
(reports.bench_analyse) through measures.table, timed three ways.

    python -m analysis.analyse_scale [--runs 26010] [--threads 1,2,4,8,16] [--chunks 128,512,1024]
        [--processes 16] [--out F.json]

1. The host's columns alone (measures.table.host_columns, the device's rhythm already computed)
   on 1, 2, 4, ... threads (CMSWEEP_ANALYSE_THREADS): if the time stops falling well before the
   cores run out, the chunks' Python holds the GIL (or the memory bus is full); then on all the
   cores with other chunk sizes (batch.CHUNK): fewer, larger chunks hold the GIL less often.
2. The same on measures.batch's worker processes (CMSWEEP_ANALYSE_WORKERS=processes: the batch
   through shared memory, no GIL shared): if this scales where threads do not, the GIL is the
   bound.
3. One whole measures.table.analyse (its default workers) with a timeline: when each host chunk asked for its rows of
   the device's rhythm, when they came, when it finished, and when the Lyapunov estimates were
   waited for: whether the host's chunks overlap the device at all.

Every timing is the best of --repeats after a warm-up call (the compiles). Prints one JSON
object and writes it to --out.
"""

import argparse
import json
import os
import threading
import time

import numpy as np

from cmsweep.measures import batch, table
from cmsweep.reports.bench_analyse import synthetic_batch

TC = 0.21


def _best(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def host_columns_on_threads(trace, window_rhythm, late_rhythm, n, repeats):
    os.environ |= {"CMSWEEP_ANALYSE_WORKERS": "threads", "CMSWEEP_ANALYSE_THREADS": str(n)}
    bad = np.zeros(len(trace.xy), bool)
    W, L = batch.ready(window_rhythm), batch.ready(late_rhythm)
    try:
        return _best(lambda: table.host_columns(trace.xy, trace.u_out, bad, TC, W, L), repeats)
    finally:
        for k in ("CMSWEEP_ANALYSE_WORKERS", "CMSWEEP_ANALYSE_THREADS"):
            os.environ.pop(k, None)


def host_columns_on_processes(trace, window_rhythm, late_rhythm, n, repeats):
    """The host's columns on n worker processes (measures.batch's, CMSWEEP_ANALYSE_WORKERS=processes);
    returns (best seconds, whether the columns equal the threads' to the bit)."""
    bad = np.zeros(len(trace.xy), bool)
    W, L = batch.ready(window_rhythm), batch.ready(late_rhythm)
    os.environ["CMSWEEP_ANALYSE_WORKERS"] = "threads"
    want = table.host_columns(trace.xy, trace.u_out, bad, TC, W, L)
    os.environ |= {"CMSWEEP_ANALYSE_WORKERS": "processes", "CMSWEEP_ANALYSE_THREADS": str(n)}
    try:
        got = table.host_columns(trace.xy, trace.u_out, bad, TC, W, L)
        seconds = _best(lambda: table.host_columns(trace.xy, trace.u_out, bad, TC, W, L), repeats)
    finally:
        for k in ("CMSWEEP_ANALYSE_WORKERS", "CMSWEEP_ANALYSE_THREADS"):
            os.environ.pop(k, None)
    same = all(np.array_equal(got[k], want[k], equal_nan=want[k].dtype.kind == "f") for k in want)
    return seconds, same


def analyse_timeline(trace):
    """One measures.table.analyse with its waiters timed (seconds from the call), and its host
    chunks where they run on threads (a worker process cannot report to this one's clock)."""
    events, lock = [], threading.Lock()
    t0 = time.perf_counter()

    def note(kind, **kw):
        with lock:
            events.append({"kind": kind, "t": time.perf_counter() - t0,
                           "thread": threading.current_thread().name, **kw})

    def timed_waiter(name, wait):
        if wait is None:
            return None

        def waiter(rows=None):
            lo = rows.start if rows is not None else 0
            note(f"{name} asked", row=lo)
            out = wait(rows) if rows is not None else wait()
            note(f"{name} came", row=lo)
            return out
        return waiter

    device_start, host_chunk = table.device_start, table._host_columns

    def timed_device_start(clean):
        windows, late, lyap = device_start(clean)
        note("device dispatched")
        return timed_waiter("windows", windows), timed_waiter("late", late), timed_waiter("lyap", lyap)

    def timed_host_chunk(*args):
        note("chunk start", runs=len(args[0]))
        out = host_chunk(*args)
        note("chunk end", runs=len(args[0]))
        return out

    table.device_start = timed_device_start
    if batch.workers() == "threads":
        table._host_columns = timed_host_chunk
    try:
        t0 = time.perf_counter()
        table.analyse(trace, TC)
        whole = time.perf_counter() - t0
    finally:
        table.device_start, table._host_columns = device_start, host_chunk
    return whole, events


def summarise_timeline(whole, events):
    """The timeline's landmarks: when the device's dispatch returned, when the first host chunk
    started computing, how long the host's chunks waited for the rhythm in all, the last chunk's
    end, and the Lyapunov wait."""
    def first(kind):
        return min((e["t"] for e in events if e["kind"] == kind), default=float("nan"))

    def last(kind):
        return max((e["t"] for e in events if e["kind"] == kind), default=float("nan"))

    waits = {}
    for e in events:
        if e["kind"].endswith(" asked"):
            waits[(e["kind"].split()[0], e["thread"], e["row"])] = e["t"]
    waited = sum(e["t"] - waits.pop((e["kind"].split()[0], e["thread"], e["row"]))
                 for e in events if e["kind"].endswith(" came") and not e["kind"].startswith("lyap"))
    lyap = [e for e in events if e["kind"].startswith("lyap")]
    return {"whole_s": whole, "dispatched_s": first("device dispatched"),
            "first_chunk_start_s": first("chunk start"), "last_chunk_end_s": last("chunk end"),
            "chunks": sum(e["kind"] == "chunk end" for e in events),
            "rhythm_waited_s_all_threads": waited,
            "lyap_asked_s": lyap[0]["t"] if lyap else None, "lyap_came_s": lyap[-1]["t"] if lyap else None}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=26010)
    p.add_argument("--threads", default="1,2,4,8,16", help="comma list of thread counts for the host's columns")
    p.add_argument("--chunks", default="128,512,1024",
                   help="other chunk sizes (runs) for the host's columns on all the cores")
    p.add_argument("--processes", type=int, default=16, help="worker processes (0: skip)")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", help="write the JSON here too")
    args = p.parse_args()
    trace = synthetic_batch(args.runs)
    table.analyse(trace, TC)                                  # the compiles
    windows, late, _ = table.device_start(trace.xy)
    window_rhythm, late_rhythm = windows(), late()
    cores = batch.threads()
    result = {"runs": args.runs, "cores": cores, "chunk": batch.CHUNK,
              "analyse_whole_s": _best(lambda: table.analyse(trace, TC), args.repeats),
              "device_s": _best(lambda: [f() for f in table.device_start(trace.xy) if f is not None], args.repeats),
              "workers": batch.workers(), "host_threads_s": {}}
    os.environ["CMSWEEP_ANALYSE_WORKERS"] = "threads"
    result["analyse_whole_on_threads_s"] = _best(lambda: table.analyse(trace, TC), args.repeats)
    os.environ.pop("CMSWEEP_ANALYSE_WORKERS")
    for n in (int(x) for x in args.threads.split(",")):
        if n <= cores:
            result["host_threads_s"][n] = host_columns_on_threads(trace, window_rhythm, late_rhythm, n, args.repeats)
            print("threads", n, result["host_threads_s"][n], flush=True)
    chunk = batch.CHUNK
    result["host_all_cores_by_chunk_s"] = {chunk: result["host_threads_s"].get(cores) or host_columns_on_threads(
        trace, window_rhythm, late_rhythm, cores, args.repeats)}
    for size in (int(x) for x in args.chunks.split(",") if x):
        batch.CHUNK = size
        result["host_all_cores_by_chunk_s"][size] = host_columns_on_threads(trace, window_rhythm, late_rhythm, cores,
                                                                           args.repeats)
        print("chunk", size, result["host_all_cores_by_chunk_s"][size], flush=True)
    batch.CHUNK = chunk
    if args.processes:
        n = min(args.processes, cores)
        seconds, same = host_columns_on_processes(trace, window_rhythm, late_rhythm, n, args.repeats)
        result["host_processes"] = {"processes": n, "seconds": seconds, "same_bits": same}
        print("processes", n, seconds, same, flush=True)
    whole, events = analyse_timeline(trace)
    result["timeline"] = summarise_timeline(whole, events) | {"workers": batch.workers()}
    result["timeline_events"] = events
    text = json.dumps(result, default=float)
    print(json.dumps({k: v for k, v in result.items() if k != "timeline_events"}, default=float))
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
