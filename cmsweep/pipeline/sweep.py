"""Running a sweep: chunks of the compiled batched rollout plus batched analysis, written
atomically as they finish, resumable, merged into instances.parquet, cells.parquet and fig7.png.

Layout of an output directory:
  run.json             configuration, package versions, and (when finished) timings and summary
  chunks/chunk-NNNNN.parquet   one per chunk, written atomically when the chunk is done
  instances.parquet    one row per instance (parameters, ic, seed, every measure)
  cells.parquet        one row per parameter cell (probabilities, class distribution, means)
  fig7.png             the two maps of Fig. 7
Re-running the same command computes only the chunks that are missing; a different
configuration in the same directory is refused unless overwrite is set.

Several processes (jax.distributed, e.g. one per node of a cluster, all seeing the same
filesystem) run one sweep with the same command: process p of n computes chunks i with
i % n == p, and process 0 waits for every chunk file, then merges. The merged files equal a
one-process run's: the chunks and their contents do not depend on who computed them.
"""

import json
import pathlib
import shutil
import sys
import time

import jax
import numpy as np
import pandas as pd

from cmsweep.engine import determinism
from cmsweep.model.body import load_body
from cmsweep.experiments.spec import GRID_KEYS, Sweep
from cmsweep.measures.table import analyse
from cmsweep.pipeline.output import write_json, write_parquet
from cmsweep.model.params import InputError, stack
from cmsweep.engine import resolve_backend, simulate

def versions():
    import mujoco

    from cmsweep import __version__
    return {"cmsweep": __version__, "jax": jax.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__, "pandas": pd.__version__, "devices": [str(d) for d in jax.devices()]}


# Instances per chunk by default. GPU: 32,768 per local device, so that the full Fig. 7 grid
# (26,010) is one call per GPU: on an H100 MJX's rate still grew 3.3x from a batch of 4096 to
# 26,010 (README "Speed"), and a call of 26,010 with the tangent needs only 225 MiB. (The insect,
# ~30x dearer per step than the muscle joint at B 4096 on the H100 because of its contacts, then
# takes many minutes per chunk: pass --chunk for finer resume points.) CPU: enough instances per mujoco.rollout call to keep every
# core busy, few enough that a chunk finishes (and is saved) every few seconds.
GPU_CHUNK_PER_DEVICE, CPU_CHUNK = 32768, 256


def default_chunk(backend, platform=None, n_devices=None):
    """platform and n_devices default to this process's JAX backend and local devices."""
    platform = platform or jax.default_backend()
    if backend == "mjx" and platform != "cpu":
        return GPU_CHUNK_PER_DEVICE * (n_devices or jax.local_device_count())
    return CPU_CHUNK


class Progress:
    def __init__(self, total, quiet):
        self.total, self.quiet, self.t0, self.done = total, quiet, time.time(), 0

    def update(self, n, skipped=False):
        self.done += n
        if skipped:
            self.t0 = time.time()
            self.skipped = getattr(self, "skipped", 0) + n
        if self.quiet:
            return
        computed = self.done - getattr(self, "skipped", 0)
        rate = computed / max(time.time() - self.t0, 1e-9)
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        print(f"\r{self.done}/{self.total} instances  {rate:8.1f} inst/s  ETA {eta:6.0f} s", end="",
              file=sys.stderr, flush=True)

    def close(self):
        if not self.quiet:
            print(file=sys.stderr)


def _prepare_dir(out, config, overwrite):
    out.mkdir(parents=True, exist_ok=True)
    run_json = out / "run.json"
    if run_json.exists():
        old = json.loads(run_json.read_text()).get("config")
        if old != config:
            if not overwrite:
                raise InputError(f"{out} holds a different sweep; use --overwrite to replace it or choose another --out")
            shutil.rmtree(out / "chunks", ignore_errors=True)
            for f in ("instances.parquet", "cells.parquet", "fig7.png"):
                (out / f).unlink(missing_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    _write_json(run_json, {"config": config, "versions": versions()})


def _write_json(path, obj):
    write_json(path, obj, indent=2, sort_keys=True, default=float)


def _simulate_chunk(sweep, body, backend, params, chunk):
    """(traces of one chunk, seconds spent compiling for it). On mjx the chunk is padded to
    `chunk` instances so that every call has the same shapes and compiles once."""
    timings = {}
    trace = simulate(body, sweep.setup, params, backend, sweep.tangent, pad_to=chunk, timings=timings)
    return trace, timings["compile_s"]


def process_share():
    """(index, count) of this process among the jax.distributed processes ((0, 1) without)."""
    return jax.process_index(), jax.process_count()


def _wait_for(paths, poll_s, timeout_s):
    t0 = time.time()
    while not all(p.exists() for p in paths):
        if time.time() - t0 > timeout_s:
            missing = sum(not p.exists() for p in paths)
            raise InputError(f"gave up after {timeout_s:.0f} s waiting for {missing} chunk(s) of the other processes")
        time.sleep(poll_s)


def run_sweep(sweep: Sweep, out, backend="auto", chunk=None, overwrite=False, quiet=False,
              process=None, wait_timeout_s=7 * 24 * 3600.0):
    """Run (or resume) a sweep into directory out. process = (index, count) shares the chunks
    between processes (default: jax.distributed's); only process 0 merges and returns the
    tables, the others return (None, None, summary of their share)."""
    out = pathlib.Path(out)
    rank, n_proc = process or process_share()
    if n_proc > 1 and overwrite:
        raise InputError("--overwrite with several processes would race; clear the output directory first")
    backend = resolve_backend(backend)
    body = load_body(sweep.setup.model, sweep.setup.tc)
    if sweep.setup.sensor not in body.sensors:
        raise InputError(f"model {sweep.setup.model} has no sensor {sweep.setup.sensor!r}")
    old_chunk = _stored_chunk(out)
    chunk = int(chunk or old_chunk or min(default_chunk(backend), _instance_total(sweep)))
    if chunk < 1:
        raise InputError("--chunk must be at least 1")
    config = sweep.config() | {"backend": backend, "chunk": chunk}
    if backend == "mjx" and determinism.active():   # a resume without --deterministic would mix the two
        config["deterministic_ops"] = True
    _prepare_dir(out, config, overwrite)

    rows, params = sweep.instances(body.n_elements)
    starts = list(range(0, len(rows), chunk))
    progress = Progress(len(rows), quiet)
    t_start, compute_s = time.time(), 0.0
    timing = {"compile_s": 0.0, "simulate_s": 0.0, "analyse_s": 0.0}   # this process, this call
    for i, s in enumerate(starts):
        path = out / "chunks" / f"chunk-{i:05d}.parquet"
        n = min(chunk, len(rows) - s)
        if i % n_proc != rank:                 # another process's share
            progress.update(n, skipped=True)
            continue
        if path.exists():
            progress.update(n, skipped=True)
            continue
        t = time.time()
        trace, compile_s = _simulate_chunk(sweep, body, backend, params[s:s + n], chunk)
        t_sim = time.time()
        df = pd.DataFrame(rows[s:s + n])
        for k, v in analyse(trace, body.tc, body).items():
            df[k] = v
        timing["analyse_s"] += time.time() - t_sim
        timing["compile_s"] += compile_s
        timing["simulate_s"] += t_sim - t - compile_s
        write_parquet(df, path, {"chunk": i, "config": config})
        compute_s += time.time() - t
        progress.update(n)
    progress.close()
    if rank != 0:
        return None, None, {"instances": sum(min(chunk, len(rows) - s) for i, s in enumerate(starts) if i % n_proc == rank),
                            "wall_s": time.time() - t_start, "compute_s": compute_s, "process": rank} | timing
    _wait_for([out / "chunks" / f"chunk-{i:05d}.parquet" for i in range(len(starts))], 1.0, wait_timeout_s)

    instances = merge(sweep, out, config, len(starts))
    cells = cell_table(instances, sweep)
    write_parquet(cells, out / "cells.parquet", {"config": config})
    from cmsweep.reports.plots import fig7_maps
    fig7_maps(cells, sweep, out / "fig7.png")
    summary = {"instances": len(instances), "wall_s": time.time() - t_start, "compute_s": compute_s,
               "rank_corr_p_ordered_vs_class": rank_correlation(cells)} | timing
    _write_json(out / "run.json", {"config": config, "versions": versions(), "summary": summary})
    return instances, cells, summary


def _instance_total(sweep):
    from cmsweep.experiments.spec import instance_count
    return instance_count(sweep)


def _stored_chunk(out):
    run_json = pathlib.Path(out) / "run.json"
    if run_json.exists():
        return json.loads(run_json.read_text()).get("config", {}).get("chunk")
    return None


def merge(sweep, out, config, n_chunks):
    parts = [pd.read_parquet(out / "chunks" / f"chunk-{i:05d}.parquet") for i in range(n_chunks)]
    df = pd.concat(parts, ignore_index=True)
    setup = sweep.setup
    df.insert(0, "model", setup.model)
    df.insert(1, "rule", setup.rule)
    df.insert(2, "sensor", setup.sensor)
    df.insert(3, "steps", setup.n_steps)
    write_parquet(df, out / "instances.parquet", {"config": config, "versions": versions()})
    return df


CLASS_SCORE = {"A": 2, "B": 1, "C": 0}


def cell_table(instances, sweep):
    keys = ["cell"] + list(GRID_KEYS)
    # P(true exponent <= delta) over the instances that have one: NaN, not 0, under --no-tangent
    true_known = instances["true_ordered"].where(np.isfinite(instances["lyap_true"])).astype(float)
    g = instances.assign(_true_known=true_known).groupby(keys, sort=True)
    cells = g.agg(n=("ic", "size"), n_diverged=("diverged", "sum"),
                  p_ordered=("ordered", "mean"), p_true_ordered=("_true_known", "mean"),
                  mean_lyap_max=("lyap_max", "mean"), mean_lyap_true=("lyap_true", "mean"),
                  p_singular=("lyap_singular", "mean"), mean_rhythmicity=("rhythmicity", "mean"),
                  p_still=("still", "mean"),
                  mean_clusters=("n_clusters", "mean")).reset_index()
    for c in "ABC":
        cells[f"frac_{c}"] = g["order_class"].apply(lambda s, c=c: float((s == c).mean())).to_numpy()
    frac = cells[["frac_A", "frac_B", "frac_C"]].to_numpy()
    cells["majority_class"] = np.array(list("ABC"))[np.argmax(frac, axis=1)]   # ties: the more ordered
    cells["class_score"] = frac @ np.array([2.0, 1.0, 0.0])
    if "speed" in instances:              # mobile bodies (locomotion.py): the insect's map
        loc = g.agg(mean_speed=("speed", "mean"), mean_heading_stability=("heading_stability", "mean"),
                    p_steady=("locomotion_onset_s", lambda s: float(np.isfinite(s).mean())))
        cells = cells.merge(loc.reset_index(), on=keys)
    if "goal_reached_s" in instances:
        reach = g.agg(p_reached=("goal_reached_s", lambda s: float(np.isfinite(s).mean())))
        cells = cells.merge(reach.reset_index(), on=keys)
    return cells


def rank_correlation(cells):
    """Spearman rank correlation between p_ordered and the mean class score over cells."""
    if len(cells) < 3:
        return float("nan")
    r = cells[["p_ordered", "class_score"]].rank().corr().iloc[0, 1]
    return float(r)
