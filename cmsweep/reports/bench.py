"""`python -m cmsweep bench`: throughput table of the engine on the default device.

Workloads (each timed after a warm-up call that compiles; compile time reported separately):
  rollout      muscle joint, Fig. 7 setup (Type-A tension), 310 chaos steps, per batch size;
               instance-steps/s counts 0.01 s physics steps of one instance, chaos updates included
  rollout+tan  the same with the tangent-space exponent (jvp) in the scan
  rollout N=24, N=48   the muscle joint with 24 and 48 fibres (analysis/make_fibres.py): cost
               against the number of elements, at the largest batch size
  insect       the insect robot (contacts), Fig. 14 setup; on MJX and, with warp-lang installed, on
               MuJoCo Warp (the warp backend)
  warp         the muscle joint on MuJoCo Warp at the largest batch size (warp-lang installed)
  lyap         the batched TISEAN-style estimator on 300-point series (series/s)
  analyse      measures.table.analyse, every column of a grid row, on a synthetic Fig. 7-like
               batch (instances/s; reports/bench_analyse.py), the device's measures alone and the
               host's columns alone (given the device's rhythm)
  reference    the reference backend (MuJoCo C mj_step + NumPy float64), one instance at a time, one core
  mujoco       the CPU baseline: the same closed loop with mujoco.rollout on all cores and the
               chaos update vectorised in NumPy (cmsweep.engine.mujoco_batch); the ratio column divides by it
  mujoco-open  open-loop mujoco.rollout on the same model, batch and cores as the mujoco rows, beside
               them (the muscle joint's unless mujoco is skipped, the insect's unless insect is): the
               controls the closed loop applied, recorded in an untimed run, replayed (a) one call
               per chaos period (nstep = substeps, the state fed back: the closed loop's physics to
               the bit, without the chaos update) and (b) one call per SEGMENT periods, each from
               the recorded state, with no outputs (MuJoCo's own rate); the lines under the table
               give closed loop / open loop per core
Memory: `call MiB` is the device memory one compiled rollout call needs (XLA's memory analysis),
`peak MiB` the device's peak so far in this process (so it carries over from earlier rows).
The table goes to stdout and, with --out, to CSV and JSON; each workload's rows also go to stderr
as they finish and into those files, so a run cut short keeps what it measured. Every body's
fastest backend on this device is recorded for --backend auto (engine.fastest).
"""

import json
import os
import pathlib
import sys
import time

import numpy as np

from cmsweep.atomic import write_atomic
from cmsweep.engine import compile_cache, determinism, fastest
from cmsweep.engine.fastest import RUNNABLE


def _device(all_local=False):
    """What a row ran on, 'gpu:NVIDIA H100 80GB HBM3'; with all_local (the rollouts, whose batch is
    split over every local device) '4x gpu:...' where there are several."""
    import jax
    devices = jax.local_devices()
    d = devices[0]
    name = f"{d.platform}:{getattr(d, 'device_kind', '')}"
    return f"{len(devices)}x {name}" if all_local and len(devices) > 1 else name


def bench_analyse_rows(sizes):
    """The analyse workload's rows (reports.bench_analyse) with their device and peak memory."""
    import jax

    from cmsweep.reports.bench_analyse import bench_analyse
    gpu = jax.default_backend() != "cpu"
    return [r | {"device": "host cpu" + (f" + {_device()}" if gpu else ""), "peak_mem_mib": _peak_mem()}
            for r in bench_analyse(sizes)]


def _peak_mem():
    import jax
    try:
        stats = jax.devices()[0].memory_stats() or {}
        return stats.get("peak_bytes_in_use", float("nan")) / 2**20
    except Exception:  # CPU devices report no memory stats
        return float("nan")


def bench_rollout(batch_sizes, n_steps=310, tangent=False, repeats=1, preset="fig7", model=None, impl="jax"):
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup, stack
    from cmsweep.config.presets import PRESETS
    from cmsweep.engine.mjx import make_rollout

    e = PRESETS[preset]
    body = load_body(model or e.model)
    setup = Setup(body.name, e.rule, e.sensor, n_steps)
    rows = []
    for B in batch_sizes:
        batch = stack([e.params(s, body.n_elements) for s in range(B)])
        run = make_rollout(body, setup, tangent, impl=impl)
        run(batch)                       # compiles (ahead of time, counted in run.compile_s)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            run(batch)
            times.append(time.perf_counter() - t)
        wall = min(times)
        steps = B * n_steps * body.substeps
        rows.append({"workload": _workload(preset, tangent, body.n_elements if model else None),
                     "backend": "warp" if impl == "warp" else "mjx", "model": body.name, "tangent": tangent,
                     "device": _device(all_local=impl != "warp"),
                     "batch": B, "wall_s": wall, "compile_s": run.compile_s,
                     "rate": steps / wall, "unit": "instance-steps/s", "peak_mem_mib": _peak_mem(),
                     "call_mem_mib": run.memory_bytes / 2**20})
    return rows


def bench_lyap(batch_sizes, n=300, repeats=2):
    from cmsweep.measures.lyapunov import lyap_spec_batch

    rows = []
    rng = np.random.default_rng(0)
    for B in batch_sizes:
        x = rng.uniform(-1, 1, (B, n)).astype(np.float32)
        t = time.perf_counter()
        lyap_spec_batch(x)
        first = time.perf_counter() - t
        wall = min(_timed(lambda: lyap_spec_batch(x)) for _ in range(repeats))
        rows.append({"workload": "lyap m=2 k=30", "backend": "jax", "device": _device(), "batch": B,
                     "wall_s": wall, "compile_s": max(first - wall, 0.0), "rate": B / wall,
                     "unit": "series/s", "peak_mem_mib": _peak_mem()})
    return rows


def _workload(preset, tangent=False, n_elements=None):
    """Row label: rollout / insect, ' N=24' for a body other than the preset's (the muscle joints
    with more fibres, analysis/make_fibres.py), '+tan' with the tangent exponent."""
    name = "insect" if preset == "fig14" else "rollout"
    if n_elements is not None:
        name += f" N={n_elements}"
    return name + ("+tan" if tangent else "")


def bench_numpy(backend, n_instances, n_steps=310, preset="fig7", model=None):
    """A row for a NumPy backend: "reference" (instances one after another on one core; the row
    is per instance) or "mujoco" (all n_instances in one batch on all cores)."""
    import dataclasses

    from cmsweep.engine import simulate
    from cmsweep.engine.mujoco_batch import sensing_model, setup_quantities
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup
    from cmsweep.config.presets import PRESETS

    e = PRESETS[preset]
    body = load_body(model or e.model)
    setup = Setup(body.name, e.rule, e.sensor, n_steps)
    plist = [e.params(s, body.n_elements) for s in range(n_instances)]
    one = backend == "reference"
    # the mujoco backend's model with sensors is compiled once per body (MuJoCo's compiler): its
    # compile column, outside the timed run as the MJX rows' compile is
    compile_s = 0.0 if one else _timed(lambda: sensing_model(body, setup_quantities(body, setup)))
    simulate(body, dataclasses.replace(setup, n_steps=2), plist, backend)     # warm-up, untimed
    wall = _timed(lambda: simulate(body, setup, plist, backend))
    return [{"workload": _workload(preset, n_elements=body.n_elements if model else None),
             "backend": "reference (1 core)" if one else f"mujoco ({os.cpu_count()} cores)", "model": body.name,
             "device": "cpu",
             "batch": 1 if one else n_instances, "wall_s": wall / n_instances if one else wall, "compile_s": compile_s,
             "rate": n_instances * n_steps * body.substeps / wall, "unit": "instance-steps/s",
             "peak_mem_mib": float("nan"), "threads": 1 if one else os.cpu_count()}]


SEGMENT = 40      # chaos periods per call of the long-call open-loop row


def record_controls(body, setup, plist, nthread=None):
    """The closed loop of the `mujoco` backend (engine.mujoco_batch) run once with what every
    chaos period started from recorded: (controls (lanes, periods, ncontrol), FULLPHYSICS states
    at the start of each period (lanes, periods, nstate), final states (lanes, nstate))."""
    from cmsweep.engine.loop import run_lanes
    from cmsweep.engine.mujoco_batch import BatchPhysics, setup_quantities

    class Recording(BatchPhysics):
        def hold(self, s, ctrl):
            starts.append(s.x.copy())
            s, contact = super().hold(s, ctrl)
            controls.append(self.control_buf[:, 0].copy())
            self.final = s.x
            return s, contact

    controls, starts = [], []
    phys = Recording(body, nthread, setup_quantities(body, setup))
    try:
        run_lanes(phys, body, setup, plist)
    finally:
        phys.close()
    return np.stack(controls, axis=1), np.stack(starts, axis=1), phys.final


def replay_open_loop(body, setup, controls, starts, nthread=None, segment=None):
    """Open-loop mujoco.rollout of a recorded closed loop (record_controls) on the adapter's model
    (with the sensors of `setup`), buffers and thread pool; returns (seconds, final states).
    segment None: one call per chaos period of nstep = substeps from the first recorded start,
    its last state the next call's start, as the closed loop's hold (the same physics to the bit).
    segment k: one call per k periods (controls repeated over their substeps), each from the
    recorded state where it starts, no state or sensor output, the solver's warm start carried
    between periods inside a call; only the calls are timed; final states None."""
    from cmsweep.engine.mujoco_batch import BatchPhysics, setup_quantities

    phys = BatchPhysics(body, nthread, setup_quantities(body, setup))
    lanes, periods = controls.shape[:2]
    phys.initial_state(lanes)                        # the pool and the buffers
    x = np.ascontiguousarray(starts[:, 0])
    n = body.substeps
    try:
        if segment:
            seconds = 0.0
            for k in range(0, periods, segment):
                x = np.ascontiguousarray(starts[:, k])
                ctrl = np.ascontiguousarray(np.repeat(controls[:, k: k + segment], n, axis=1))
                t = time.perf_counter()
                phys.pool.rollout(phys.models, phys.datas, x, ctrl, control_spec=phys.CONTROL_SPEC,
                                  skip_checks=True, nstep=ctrl.shape[1])
                seconds += time.perf_counter() - t
            return seconds, None
        t = time.perf_counter()
        for k in range(periods):
            phys.control_buf[:] = controls[:, k: k + 1]
            phys.pool.rollout(phys.models, phys.datas, x, phys.control_buf, control_spec=phys.CONTROL_SPEC,
                              skip_checks=True, nstep=n, state=phys.state_buf, sensordata=phys.sensor_buf)
            x = phys.state_buf[:, -1].copy()
        return time.perf_counter() - t, x
    finally:
        phys.close()


def bench_open_loop(n_instances, n_steps=310, preset="fig7", model=None):
    """The two open-loop rows (module docstring, mujoco-open) for the batch of the `mujoco` row."""
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup
    from cmsweep.config.presets import PRESETS

    e = PRESETS[preset]
    body = load_body(model or e.model)
    setup = Setup(body.name, e.rule, e.sensor, n_steps)
    plist = [e.params(s, body.n_elements) for s in range(n_instances)]
    nthread = os.cpu_count()
    controls, starts, _ = record_controls(body, setup, plist, nthread)
    rows = []
    for segment in (None, SEGMENT):
        wall, _ = replay_open_loop(body, setup, controls, starts, nthread, segment)
        how = f"calls of {min(segment, n_steps) * body.substeps} steps" if segment else "per period"
        rows.append({"workload": _workload(preset, n_elements=body.n_elements if model else None),
                     "backend": f"open loop, {how} ({nthread} cores)", "device": "cpu", "batch": n_instances,
                     "wall_s": wall, "compile_s": 0.0, "rate": n_instances * n_steps * body.substeps / wall,
                     "unit": "instance-steps/s", "peak_mem_mib": float("nan"), "threads": nthread})
    return rows


def step_cost(batch=4096):
    """XLA's cost analysis of one compiled, batched physics step (the muscle-joint Fig. 7 body):
    FLOPs and bytes accessed per instance-step, for the roofline estimate. XLA counts the body of
    a loop once, so the constraint solver's iterations are counted as one (a lower bound)."""
    import jax
    import jax.numpy as jnp

    from cmsweep.engine import mjx_physics as physics
    from cmsweep.model.body import load_body
    from cmsweep.config.presets import PRESETS
    from cmsweep.engine.mjx import initial_data
    from cmsweep.engine.mjx_models import put_model

    body = load_body(PRESETS["fig7"].model)
    mx = put_model(body.mj_model)
    d = initial_data(mx)
    rng = np.random.default_rng(0)
    db = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), d)
    db = db.replace(ctrl=jnp.asarray(rng.uniform(0, 1, (batch, body.mj_model.nu)), jnp.float32))

    def run(d):
        with jax.default_matmul_precision("highest"):
            return jax.vmap(lambda x: physics.step(mx, x))(d)

    cost = jax.jit(run).lower(db).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return {"batch": batch, "flops_per_step": cost.get("flops", float("nan")) / batch,
            "bytes_per_step": cost.get("bytes accessed", float("nan")) / batch}


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _closed_loop(rows, workload):
    """The `mujoco` (closed-loop) row of a workload family, or None."""
    return next((b for b in rows if b["backend"].startswith("mujoco (") and b["workload"] == workload), None)


def format_table(rows):
    """The table; the ratio column divides by the mujoco row of the same workload family; a line
    per family with open-loop rows gives closed loop / open loop per core."""
    def base_of(r):
        base = _closed_loop(rows, r["workload"].split("+")[0])
        return base["rate"] if base else None
    head = f"{'workload':<14} {'backend':<40} {'device':<26} {'batch':>6} {'rate':>12} {'unit':<17} " \
           f"{'wall s':>8} {'compile s':>9} {'call MiB':>9} {'peak MiB':>9} {'x mujoco':>11}"
    lines = [head]
    for r in rows:
        base = base_of(r)
        ratio = r["rate"] / base if base and r["unit"] == "instance-steps/s" else float("nan")
        lines.append(f"{r['workload']:<14} {r['backend']:<40} {r['device'][:26]:<26} {r['batch']:>6} "
                     f"{r['rate']:>12.4g} {r['unit']:<17} {r['wall_s']:>8.3f} {r['compile_s']:>9.1f} "
                     f"{r.get('call_mem_mib', float('nan')):>9.0f} {r['peak_mem_mib']:>9.0f} {ratio:>8.2f}")
    def per_core(row):
        return row["rate"] / row["threads"]
    for r in rows:
        closed = _closed_loop(rows, r["workload"])
        if r["backend"].startswith("open loop") and closed and closed["batch"] == r["batch"]:
            lines.append(f"{r['workload']}: closed loop / {r['backend']}, per core: "
                         f"{per_core(closed):.4g} / {per_core(r):.4g} = {per_core(closed) / per_core(r):.2f}")
    return "\n".join(lines)


WORKLOADS = ("reference", "mujoco", "mujoco-open", "rollout", "tangent", "elements", "lyap", "analyse", "insect", "warp")
FIBRE_MODELS = ("muscle_joint_24", "muscle_joint_48")   # cost against the number of elements


def run_bench(quick, out=None, steps=None, sizes=None, skip=(), analyse_sizes=None, insect_sizes=None):
    """The table. steps: chaos steps of the rollout workloads (default 310, the insect 353; the
    rate per instance-step does not depend on it, the wall time does); sizes: rollout batch
    sizes; skip: names of WORKLOADS to leave out; analyse_sizes: batch sizes of "analyse"."""
    import jax
    unknown = set(skip) - set(WORKLOADS)
    if unknown:
        from cmsweep.errors import InputError
        raise InputError(f"--skip: unknown workload(s) {', '.join(sorted(unknown))}; choose from {', '.join(WORKLOADS)}")
    gpu = jax.default_backend() != "cpu"
    if quick:
        default_sizes, lyap_sizes = ([1024] if gpu else [16]), ([8192, 65536] if gpu else [64])
        analyse_sizes = analyse_sizes or ([8192] if gpu else [256])
    else:
        default_sizes, lyap_sizes = ([256, 1024, 4096, 16384, 32768] if gpu else [16, 64]), \
                                    ([1024, 8192, 32768, 65536] if gpu else [64, 256])
    sizes = list(sizes or default_sizes)
    n_steps, insect_steps = steps or 310, steps or 353
    want = [w for w in WORKLOADS if w not in skip]
    cache = compile_cache.enable()          # the MJX rows' compile seconds depend on what it holds
    cached = len(os.listdir(cache)) if cache else 0
    rows = []

    def add(new):
        # each workload's rows as they finish, on stderr and with --out in its files: a run cut
        # short (a time limit) keeps what it measured
        rows.extend(new)
        for r in new:
            print(f"bench: {r['workload']}, {r['backend']}, B {r['batch']}: {r['rate']:.3g} {r['unit']}", file=sys.stderr,
                  flush=True)
        if out:
            _write_rows(rows, out)

    if "reference" in want:
        add(bench_numpy("reference", 4, n_steps))
    if "mujoco" in want:
        add(bench_numpy("mujoco", 64 if quick else 1024, n_steps))
    if "mujoco-open" in want and "mujoco" in want:      # beside the mujoco row, for its ratio
        add(bench_open_loop(64 if quick else 1024, n_steps))
    if "rollout" in want:
        add(bench_rollout(sizes, n_steps))
    if "tangent" in want:
        add(bench_rollout(sizes[-1:], n_steps, tangent=True))
    if "elements" in want:                    # 24 and 48 fibres at the largest batch (12: above)
        for model in FIBRE_MODELS:
            if "mujoco" in want:
                add(bench_numpy("mujoco", 64 if quick else 1024, n_steps, model=model))
            add(bench_rollout(sizes[-1:], n_steps, model=model))
    if "lyap" in want:
        add(bench_lyap(lyap_sizes))
    if "analyse" in want:
        add(bench_analyse_rows(analyse_sizes or ([1024, 8192, 26010] if gpu else [256, 1024])))
    if "insect" in want:                      # the insect (contacts), Fig. 14
        insect = insect_sizes or (([1024] if quick else [256, 1024, 4096]) if gpu else [4])
        add(bench_numpy("reference", 2, insect_steps, "fig14"))
        add(bench_numpy("mujoco", 64 if quick or not gpu else 1024, insect_steps, "fig14"))
        if "mujoco-open" in want:
            add(bench_open_loop(64 if quick or not gpu else 1024, insect_steps, "fig14"))
        add(bench_rollout(insect, insect_steps, preset="fig14"))
        if RUNNABLE["warp"]():
            add(bench_rollout(insect, insect_steps, preset="fig14", impl="warp"))
    if "warp" in want and RUNNABLE["warp"]():   # the muscle joint on MuJoCo Warp, beside the rollout rows
        add(bench_rollout(sizes[-1:], n_steps, impl="warp"))
    table = format_table(rows)
    chosen = fastest.record(rows)
    table += "\n--backend auto on this device now picks: " + ", ".join(f"{m} {b}" for m, b in sorted(chosen.items()))
    table += f" ({fastest.path()})"
    cost = step_cost(4096 if gpu else 64)
    table += (f"\nXLA cost of one batched physics step (batch {cost['batch']}): "
              f"{cost['flops_per_step']:.4g} FLOP and {cost['bytes_per_step']:.4g} bytes per instance-step")
    if determinism.active():
        table += "\nXLA deterministic GPU ops: on (--deterministic)"
    table += (f"\nJAX persistent compilation cache: {cache} ({cached} entries before this run)" if cache
              else "\nJAX persistent compilation cache: off")
    if out:
        _write_rows(rows, out)
    return table


def _write_rows(rows, out):
    """OUT.csv and OUT.json of the rows, each written whole or not at all."""
    import pandas as pd
    write_atomic(f"{out}.csv", lambda tmp: pd.DataFrame(rows).to_csv(tmp, index=False))
    write_atomic(f"{out}.json", lambda tmp: pathlib.Path(tmp).write_text(json.dumps(rows, indent=1, default=float)))
