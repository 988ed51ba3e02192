"""Running a sweep: chunks of the batched rollout plus batched analysis, written atomically as
they finish, resumable, merged into instances.parquet, cells.parquet and traces.parquet; the
caller draws fig7.png, orbit_diagram.png and explore.html from them (reports.sweep_figures).

Layout of an output directory:
  run.json             configuration, package versions, and (when finished) timings and summary
  chunks/chunk-NNNNN.parquet   one per chunk, written atomically when the chunk is done
  chunks/traces-NNNNN.parquet  the chunk's traces, written just before it (unless traces=False)
  instances.parquet    one row per instance (parameters, ic, seed, every measure)
  cells.parquet        one row per parameter cell (probabilities, class distribution, means)
  traces.parquet       one row per instance: (x, y) per step, u_out at the end (pipeline/traces.py)
  fig7.png             the two maps of Fig. 7            } drawn by the caller
  orbit_diagram.png    late x, y against a               } (reports/sweep_figures.py)
  explore.html         the interactive explorer of the maps and runs
Re-running the same command computes only the chunks that are missing or damaged: a chunk file
is kept only if it reads, its metadata is this configuration's and this chunk's, and its rows
are this chunk's instances (and, when traces are kept, so does its traces file). A different
configuration in the same directory is refused unless overwrite is set; whether traces are kept
is not part of the configuration (the rows are the same).

On a Ray cluster (ray: pipeline.ray_tasks) every missing chunk is a task that computes it and
writes its files into the shared directory, as this process would; the driver then reads and
checks them like a resumed run's and merges. The merged files equal a one-process run's: the
chunks and their contents do not depend on who computed them.
"""

import dataclasses
import json
import os
import pathlib
import shutil
import sys
import time

import jax
import numpy as np
import pandas as pd
import pyarrow as pa

from cmsweep.engine import JAX_BACKENDS, determinism, resolve_backend, simulate
from cmsweep.errors import InputError
from cmsweep.config.spec import Sweep, instance_count
from cmsweep.measures.table import analyse, start_host_workers
from cmsweep.model.body import load_body
from cmsweep.pipeline import traces as trace_files
from cmsweep.pipeline.cells import cell_table, rank_correlation
from cmsweep.pipeline.output import read_metadata, write_json, write_parquet
from cmsweep.pipeline.progress import Progress


def versions():
    import mujoco

    from cmsweep import __version__
    return {"cmsweep": __version__, "jax": jax.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__, "pandas": pd.__version__, "devices": [str(d) for d in jax.devices()]}


# Instances per chunk by default. GPU: 32,768 per local device, so that the full Fig. 7 grid
# (26,010) is one call per GPU: on an H100 MJX's rate still grew 3.3x from a batch of 4096 to
# 26,010 (README "Speed"), and a call of 26,010 with the tangent needs only 225 MiB. (The insect,
# ~30x dearer per step than the muscle joint at B 4096 on the H100 because of its contacts, then
# takes many minutes per chunk: pass --chunk for finer resume points.) CPU (the mujoco and
# reference backends, and mjx on a CPU): 16 instances per core, enough per mujoco.rollout call to
# keep every core busy, few enough that a chunk finishes (and is saved, and the progress moves)
# every few seconds: 32 on a 2-core machine (the README's first-try grid of 45 instances is two
# chunks; measured 14-15 s either way), 256 on 16 cores. A Ray task's chunk: CPU_CHUNK.
GPU_CHUNK_PER_DEVICE, CPU_CHUNK_PER_CORE, CPU_CHUNK = 32768, 16, 256


def default_chunk(backend, platform=None, n_devices=None, cores=None):
    """platform, n_devices and cores default to this process's JAX backend, local devices and
    the machine's cores."""
    platform = platform or jax.default_backend()
    if backend == "warp" and platform != "cpu":          # one device
        return GPU_CHUNK_PER_DEVICE
    if backend == "mjx" and platform != "cpu":
        return GPU_CHUNK_PER_DEVICE * (n_devices or jax.local_device_count())
    return CPU_CHUNK_PER_CORE * (cores or os.cpu_count() or 1)


class DamagedChunk(Exception):
    """A chunk file that is not what this sweep writes for that chunk; the message says how."""


@dataclasses.dataclass(frozen=True)
class Chunks:
    """The chunk files of one sweep: chunk i holds rows[i * size:(i + 1) * size] (rows: the
    sweep's instance row dicts) in directory `dir`, with metadata(i) in the file."""

    dir: pathlib.Path
    config: dict
    rows: list
    size: int

    def __len__(self):
        return len(range(0, len(self.rows), self.size))

    def path(self, i):
        return self.dir / f"chunk-{i:05d}.parquet"

    def span(self, i):
        return slice(i * self.size, min((i + 1) * self.size, len(self.rows)))

    def rows_of(self, i):
        return self.rows[self.span(i)]

    def traces_path(self, i):
        return self.dir / f"traces-{i:05d}.parquet"

    def read_traces(self, i):
        """Chunk i's traces table, checked like read(): DamagedChunk if it is missing, does not
        read, or is not this chunk's (metadata, cell and ic in order)."""
        if not self.traces_path(i).exists():
            raise DamagedChunk("its traces file is missing")
        try:
            tab, meta = trace_files.read_table(self.traces_path(i))
        except (pa.ArrowException, OSError, ValueError, KeyError) as err:
            first = str(err).splitlines()[0] if str(err) else repr(err)
            raise DamagedChunk(f"its traces file cannot be read: {first}") from None
        if meta.get("config") != self.config or meta.get("chunk") != i:
            raise DamagedChunk("its traces file is not this sweep's chunk")
        expected = self.rows_of(i)
        for col in ("cell", "ic"):
            if col not in tab.column_names or tab.column(col).to_pylist() != [r[col] for r in expected]:
                raise DamagedChunk(f"its traces' {col} column is not this chunk's")
        return tab

    def metadata(self, i):
        return {"chunk": i, "config": self.config}

    def read(self, i):
        """Chunk i's table as written, or DamagedChunk: the file must read, carry metadata(i),
        and hold this chunk's instances (their number, and cell, ic, seed in order)."""
        try:
            df = pd.read_parquet(self.path(i))
        except (pa.ArrowException, OSError, ValueError) as err:
            raise DamagedChunk(f"cannot be read: {str(err).splitlines()[0]}") from None
        try:
            meta = read_metadata(self.path(i))
        except (KeyError, TypeError, ValueError):      # no cmsweep metadata, or not JSON
            meta = None
        if not isinstance(meta, dict) or meta.get("config") != self.config:
            raise DamagedChunk("not written by this sweep's configuration")
        if meta.get("chunk") != i:
            raise DamagedChunk(f"its metadata says chunk {meta.get('chunk')}")
        expected = self.rows_of(i)
        if len(df) != len(expected):
            raise DamagedChunk(f"row count {len(df)}, expected {len(expected)}")
        for col in ("cell", "ic", "seed"):
            if col not in df or df[col].tolist() != [r[col] for r in expected]:
                raise DamagedChunk(f"its {col} column is not this chunk's")
        return df


def run_sweep(sweep: Sweep, out, backend="auto", chunk=None, overwrite=False, quiet=False, traces=True,
              ray=None, ray_cpus=None):
    """Run (or resume) a sweep into directory out: (instances, cells, summary). traces: keep
    every instance's trace in traces.parquet (False: none, and an older traces.parquet is
    removed). ray: the address of a Ray cluster (pipeline.ray_tasks.connect) to compute the
    chunks on, one task each, with ray_cpus cores per CPU task; None: in this process. The
    figures (fig7.png, orbit_diagram.png, explore.html) are the caller's to draw from these files
    (reports.sweep_figures.draw_sweep)."""
    if ray is None:
        return _run_sweep(sweep, out, backend, chunk, overwrite, quiet, traces)
    from cmsweep.pipeline import ray_tasks
    with ray_tasks.connect(ray):
        return _run_sweep(sweep, out, backend, chunk, overwrite, quiet, traces, cluster=True, ray_cpus=ray_cpus)


def _run_sweep(sweep, out, backend, chunk, overwrite, quiet, traces, cluster=False, ray_cpus=None):
    out = pathlib.Path(out)
    if cluster:
        from cmsweep.pipeline import ray_tasks
        n_gpus = ray_tasks.cluster_gpus()
        backend = ("mjx" if n_gpus else "mujoco") if backend == "auto" else resolve_backend(backend)
        if backend == "mjx" and n_gpus:
            resources, nthread = {"num_gpus": 1, "num_cpus": 1}, None
        else:
            nthread = ray_tasks.cores_per_task(ray_cpus)
            resources = {"num_cpus": nthread}
    else:
        backend = resolve_backend(backend)
    body = load_body(sweep.setup.model, sweep.setup.tc)
    if sweep.setup.sensor not in body.sensors:
        raise InputError(f"model {sweep.setup.model} has no sensor {sweep.setup.sensor!r}")
    n = instance_count(sweep)
    if cluster and backend == "mjx" and n_gpus:    # one chunk per GPU at least, as many as fit
        default = min(GPU_CHUNK_PER_DEVICE, -(-n // n_gpus))
    elif cluster:
        default = min(CPU_CHUNK, n)
    else:
        default = min(default_chunk(backend), n)
    chunk = int(chunk or _stored_chunk(out) or default)
    if chunk < 1:
        raise InputError("--chunk must be at least 1")
    config = sweep.config() | {"backend": backend, "chunk": chunk}
    if backend in JAX_BACKENDS and determinism.active():   # a resume without --deterministic would mix the two
        config["deterministic_ops"] = True
    _prepare_dir(out, config, overwrite)

    rows, params = sweep.instances(body.n_elements)
    chunks = Chunks(out / "chunks", config, rows, chunk)
    tables = _valid_chunks(chunks, traces)
    todo = [i for i in range(len(chunks)) if i not in tables]
    progress = Progress(len(rows), sum(len(t) for t in tables.values()), quiet)
    t_start = time.time()
    timing = {"compile_s": 0.0, "simulate_s": 0.0, "analyse_s": 0.0, "compute_s": 0.0}   # this call's chunks
    if cluster:
        job = ChunkJob(sweep, config, chunks.dir.resolve(), traces, nthread)   # the tasks' cwd is not ours
        done = ray_tasks.map_tasks(job, todo, resources, name=lambda i: f"chunk {i}")
    else:
        job = ChunkJob.with_instances(sweep, config, traces, body, chunks, params)
        done = ((i, job(i)) for i in todo)
    for i, stats in done:
        for k in timing:
            timing[k] += stats[k]
        progress.update(stats["instances"])
    progress.close()
    for i in todo:                     # as written (by this process or a task), checked as on a resume
        try:
            tables[i] = chunks.read(i)
        except DamagedChunk as err:
            raise InputError(f"{chunks.path(i)} is damaged just after it was written ({err}); "
                             f"the same command recomputes it") from None

    instances = merge(sweep, out, config, [tables[i] for i in range(len(chunks))])
    cells = cell_table(instances)
    write_parquet(cells, out / "cells.parquet", {"config": config})
    if traces:
        _merge_traces(chunks, out, config)
    else:
        (out / "traces.parquet").unlink(missing_ok=True)
    summary = {"instances": len(instances), "wall_s": time.time() - t_start, "chunks_computed": len(todo),
               "rank_corr_p_ordered_vs_class": rank_correlation(cells),
               "rank_corr_p_true_ordered_vs_class": rank_correlation(cells, "p_true_ordered")} | timing
    if cluster:
        summary["ray_tasks"] = len(todo)
    _write_json(out / "run.json", {"config": config, "versions": versions(), "summary": summary})
    return instances, cells, summary


def _valid_chunks(chunks, traces):
    """{chunk: its table} of the chunk files on disk that pass the resume checks (Chunks.read,
    and read_traces when traces are kept); a damaged one is left out with a warning."""
    tables, untraced = {}, []
    for i in range(len(chunks)):
        if not chunks.path(i).exists():
            continue
        try:
            df = chunks.read(i)
            if traces and not chunks.traces_path(i).exists():
                untraced.append(i)
                continue
            if traces:
                chunks.read_traces(i)
            tables[i] = df
        except DamagedChunk as err:
            print(f"cmsweep: warning: chunk {i} is damaged ({err}); recomputing it", file=sys.stderr)
    if untraced:
        print(f"cmsweep: warning: {len(untraced)} chunk(s) on disk have no traces (a run with --no-traces?); "
              f"recomputing them", file=sys.stderr)
    return tables


@dataclasses.dataclass(frozen=True)
class ChunkJob:
    """Computing chunk i of a sweep and writing its files (traces first, then the chunk file,
    each atomically): job(i) -> its timings. Pickles small (the sweep, not its rows), so that a
    Ray task gets it as its function; the body, rows and parameters are made once per process.
    nthread: the mujoco backend's threads (default all cores)."""

    sweep: Sweep
    config: dict
    dir: pathlib.Path
    traces: bool = True
    nthread: int | None = None

    def __getstate__(self):
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)

    @classmethod
    def with_instances(cls, sweep, config, traces, body, chunks, params):
        """A job for this process that takes the body, chunks and Params its caller built, instead
        of building the sweep's instances a second time."""
        job = cls(sweep, config, chunks.dir, traces)
        object.__setattr__(job, "_made", (body, chunks, params))
        return job

    def _setup(self):
        if "_made" not in self.__dict__:
            body = load_body(self.sweep.setup.model, self.sweep.setup.tc)
            rows, params = self.sweep.instances(body.n_elements)
            object.__setattr__(self, "_made", (body, Chunks(self.dir, self.config, rows, self.config["chunk"]), params))
        return self.__dict__["_made"]

    def __call__(self, i):
        body, chunks, params = self._setup()
        start_host_workers()     # the analysis's worker processes start while the chunk simulates
        t = time.time()
        trace, compile_s = _simulate_chunk(self.sweep, body, self.config["backend"], params[chunks.span(i)],
                                           chunks.size, self.nthread)
        t_sim = time.time()
        df = pd.DataFrame(chunks.rows_of(i))
        for k, v in analyse(trace, body.tc, body).items():
            df[k] = v
        t_an = time.time()
        if self.traces:       # before the chunk file: a chunk on disk always has its traces
            tab = trace_files.table(chunks.rows_of(i), trace)
            trace_files.write(tab, chunks.traces_path(i), trace_files.metadata(tab, **chunks.metadata(i)))
        write_parquet(df, chunks.path(i), chunks.metadata(i))
        return {"instances": len(df), "compile_s": compile_s, "simulate_s": t_sim - t - compile_s,
                "analyse_s": t_an - t_sim, "compute_s": time.time() - t}


def _simulate_chunk(sweep, body, backend, params, chunk, nthread=None):
    """(traces of one chunk, seconds spent compiling for it). On mjx the chunk is padded to
    `chunk` instances so that every call has the same shapes and compiles once."""
    timings = {}
    trace = simulate(body, sweep.setup, params, backend, sweep.tangent, pad_to=chunk, timings=timings,
                     nthread=nthread)
    return trace, timings["compile_s"]


def merge(sweep, out, config, parts):
    """instances.parquet from the chunks' tables (in chunk order), the setup's columns in front."""
    df = pd.concat(parts, ignore_index=True)
    setup = sweep.setup
    df.insert(0, "model", setup.model)
    df.insert(1, "rule", setup.rule)
    df.insert(2, "sensor", setup.sensor)
    df.insert(3, "steps", setup.n_steps)
    df.insert(4, "reading", setup.reading)
    write_parquet(df, out / "instances.parquet", {"config": config, "versions": versions()})
    return df


def _merge_traces(chunks, out, config):
    """traces.parquet from the chunks' traces files (in chunk order) and the merged table, or
    None, with a warning, if one of them is missing or damaged."""
    parts = []
    for i in range(len(chunks)):
        try:
            parts.append(chunks.read_traces(i))
        except DamagedChunk as err:
            print(f"cmsweep: warning: traces.parquet not written: chunk {i}: {err}", file=sys.stderr)
            (out / "traces.parquet").unlink(missing_ok=True)
            return None
    tab = pa.concat_tables(parts).replace_schema_metadata(None)
    trace_files.write(tab, out / "traces.parquet", trace_files.metadata(tab, config=config))
    return tab


def _prepare_dir(out, config, overwrite):
    out.mkdir(parents=True, exist_ok=True)
    run_json = out / "run.json"
    if run_json.exists():
        old = json.loads(run_json.read_text()).get("config")
        if old != config:
            if not overwrite:
                raise InputError(f"{out} holds a different sweep; use --overwrite to replace it or choose another --out")
            shutil.rmtree(out / "chunks", ignore_errors=True)
            for f in ("instances.parquet", "cells.parquet", "traces.parquet", "fig7.png", "explore.html"):
                (out / f).unlink(missing_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    _write_json(run_json, {"config": config, "versions": versions()})


def _stored_chunk(out):
    run_json = pathlib.Path(out) / "run.json"
    if run_json.exists():
        return json.loads(run_json.read_text()).get("config", {}).get("chunk")
    return None


def _write_json(path, obj):
    write_json(path, obj, indent=2, sort_keys=True, default=float)
