"""Every GPU measurement of docs/performance.md in one time-boxed call on a GPU machine.

    OUT=DIR python -m analysis.gpu_run [--limit 550] [--only grid,lyap,...] [--small]

Run from the repository root: the sweep spec, the reproduce target and the child processes are
found relative to it.

Runs the items in the order of main's item() calls (warpcause, callsize, search, searchgen, searchwarp,
insectsearch, then the rest as listed below; with --only, the named ones in that order), each only
if the seconds left under --limit cover what it usually needs, each in a try block (a failure is
recorded and the next item runs), and rewrites DIR/rows.json after each (bench rows + notes:
timings, failures, the grid summary), so a call stopped at its limit still returns what finished.
Items:

  grid       the full-resolution Fig. 7 grid (sweeps/fig7_full.toml, one chunk of 26,010) with the
             compile / simulate / analyse split; cells CSV, fig7 PNG and instances parquet to DIR
  lyap       the batched Lyapunov estimator, series/s at 8192, 32768, 65536 series
  analysescale  why analyse's host share does not shrink with the cores (analysis.analyse_scale at
             26,010 runs, in a child process): the host's columns on 1-16 threads and on 16 worker
             processes, and one analyse's timeline of host chunks and device waits; DIR/analyse_scale.json
  analyse    bench's analyse rows at 2,816 and 26,010 runs: the whole analysis, the device's
             measures alone and the host's columns alone (reports.bench_analyse)
  mujoco     the CPU baseline (batched MuJoCo C on all cores), muscle joint
  tangent    MJX rollout with the tangent exponent at 26,010
  insect     insect (contacts): batched MuJoCo C at 1024 and MJX at 4096
  rollout    MJX rollout at 1024, 4096 and 26,010 (batch scaling)
  bigbatch   MJX rollout at 65,536 and 262,144 (how far the batch scaling goes past the grid)
  breakdown  ms per batched physics step at 26,010: mjx.forward, mjx.step, physics.step, unroll 4
  reproduce  `cmsweep reproduce --backend mjx --out analysis/results/reproduce_gpu` (resumes: only the
             claims not saved there yet), in a child process with the time left; tarred to DIR
  elements   24 and 48 fibres, batched MuJoCo C at 4096 and MJX at 26,010
  cost       XLA's cost analysis of one physics step (bench.step_cost)
  multiproc  a small grid through a local Ray cluster (`--ray local`: each chunk a task on a GPU
             of its own) against the one-process run: equal tables? (The jax.distributed path
             this replaces wrote nothing in 266 s with two processes on one H200:
             analysis/results/determinism/multiproc_one_gpu_h200.txt)
  tuning     the muscle joint at 26,010 and the insect at 32 in child processes, one per setting
             of TUNING (XLA flags, MJX's sparse Jacobian): rate, and the largest |x, y| difference from the default run
             after one chaos step
  profile    where the MJX time of one chunk of the full grid goes: the grid's 26,010 instances
             (sweeps/fig7_full.toml's parameters) over PROFILE_STEPS chaos steps, with and without
             the tangent, traced with jax.profiler in a child process (command buffers off, so
             every kernel is its own event): device time per HLO op, grouped by the op's JAX name
             stack (MJX's named stages: the constraint solver's setup, iterations and line search,
             the position, velocity, actuation and acceleration stages, integration; then by loop
             depth: cmsweep's step outside mjx.forward, the per-chaos-step update and tangent),
             launches and host copies per physics step; beside it in this process XLA's
             cost analysis of one physics step at 26,010 and a device copy's bandwidth (the
             roofline), and with GPU_RUN_PROFILE_DEFAULT_FLAGS=1 the same programs' wall time with
             the default flags (CUDA graphs)
  mjwarp     the muscle joint on MuJoCo Warp beside MJX and the cores' MuJoCo C: `cmsweep bench`
             in child processes with --sizes 2816,26010 (its warp row at 26,010) and --sizes
             2816 (warp at 2,816, a search generation's batch), each recording --backend auto's
             choice in its own CMSWEEP_FASTEST file; then warp with the twin exponent at 26,010
  gridwarp   the full Fig. 7 grid (sweeps/fig7_full.toml, --no-explore) on --backend warp and then
             on mjx, each in its own process: whole-job split, and how far the two tables agree
  searchgen  two muscle-joint search generations (sweeps/search/muscle_joint.toml's claims,
             SEARCH_POPULATION x 8 ICs) on mjx, stage by stage: the first (with its compiles),
             then the next one's new candidates (compiled shapes reused): each engine call's
             simulate (one per body: its loops, batch, padded size, steps, seconds), and the
             host's work left outside the calls (the instance models and the predicates run
             beside them: before the first call, between calls, after the last), with the
             search's multiplier tie-break (the rest states' Newton in host processes beside the calls);
             then the last generation's calls again, one after another with the search's workers
             idle ("alone": the calls' own cost, against their cost inside the generation), and
             beside a busy process per core for each of the search's two pools ("beside busy
             processes"); GPU_RUN_SEARCHGEN_FIRST_ONLY=1 skips the next generation. On a GPU a
             generation runs the union body's three bodies as one call (experiments.evaluate.unites);
             before the next generation the same candidates run with each body its own call ("next,
             bodies apart", compiling those programs), whose calls are replayed alone too: the
             union's call and the three bodies' calls side by side in one run
             (GPU_RUN_SEARCHGEN_UNITE=1 does the same on a CPU)
  searchwarp the same on warp (MuJoCo Warp's kernels), with the CUDA graphs warp captured in each
             call (warp_graph_captures) and one more replay with warp's graph caches unbounded
  warpcause  why warp's physics steps cost more in a search's calls than in bench's: the muscle
             joint on warp at a search's call size (2,048 runs, 40 chaos steps), ms a physics step
             for the body as compiled, with per-instance body fields drawn from the search's
             space, beside a thread running pure Python at a 5 ms and at WARP_SWITCH_S's
             thread switch interval (engine.mjx), and beside a busy process per core at
             cmsweep.processes.BESIDE_NICE (as a search's judging workers), each after its compile
  callsize  what a search call's size costs on MJX: the muscle joint (Fig. 3's loop, the body as
             compiled: body fields change leaves' values, not a step's work) at 2,048 and 10,240
             runs x 20 chaos steps, ms a physics
             step, in child processes: with XLA's default flags, with the command buffers widened to
             the loops (LOOPS), and three processes at 2,048 started together on the one GPU (can
             the latency-bound calls of a generation share the card?); with the default flags also
             the askew body at 8,192 and the disproportionate body at 2,048 (with the muscle joint
             at 10,240, the three 310-step bodies' calls of a generation) and the union body
             (mjcf/muscle_joint_union, all 28 fibres) at their 20,480 runs: their one call's cost a
             physics step against the three calls', side by side in one process, without the
             search's body fields
  search     the muscle joint's GPU search (GPU_SEARCHES: analysis/results/searches/muscle_joint_gpu_h100,
             sweeps/search/muscle_joint.toml at a population of 256 on 8 ICs, on mjx), resumed for
             as many generations as the time left allows (kept in /tmp between calls on a warm
             machine); the search folder to DIR/searches/, to be committed
  insectsearch  the same for the insect's (analysis/results/searches/insect_bounded_gpu:
             sweeps/search/insect_bounded_gpu.toml, the armature-bounded space with the chaos period
             on 7 values, at a population of 256 on 8 ICs, on warp; started where nothing is
             committed yet)
  multigpu   `cmsweep bench` (rollouts at 4096, 26,010 and 26,010 per GPU; the insect) and
             the full Fig. 7 grid on all local GPUs, then the same on the first of them
             (CUDA_VISIBLE_DEVICES), each in its own process: speed-ups, and how far the tables
             agree (not bitwise: with XLA's default GPU ops two processes on one GPU already
             differ, analysis.gpu_determinism)

--small shrinks every size so the script can be checked on a CPU. The committed runs on one H100:
analysis/results/bench/h100_linesearch50.* from an earlier order of the same items (before the insect's
line-search cap); analysis/results/bench/h100_targets.* and the full grid in analysis/results/grid_h100 from
`--limit 540` at commit e1855be, before `bigbatch` existed (docs/performance.md, "Targets");
analysis/results/bench/h100_fibres_24_48_tuning.* from `--only elements,cost,tuning --limit 230` at commit
1275c1c.
"""

import argparse
import contextlib
import dataclasses
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time
import traceback

T0 = time.time()
ROOT = pathlib.Path(__file__).resolve().parent.parent     # the repository root (tune_child's processes)
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")   # leave memory for reproduce's child

import jax  # noqa: E402
import numpy as np  # noqa: E402

from cmsweep.reports import bench  # noqa: E402
from cmsweep.reports.bench import bench_analyse_rows, bench_lyap, bench_numpy, bench_rollout, format_table  # noqa: E402

ITEMS = ("grid", "lyap", "analyse", "mujoco", "tangent", "insect", "rollout", "bigbatch", "breakdown", "reproduce", "elements", "cost",
         "tuning", "multiproc", "multigpu", "profile", "mjwarp", "gridwarp", "searchgen",
         "searchwarp", "insectsearch", "search", "warpcause", "callsize", "analysescale")
PROFILE_STEPS = 12     # chaos steps of the profiled chunk (cost is linear in them; > TANGENT_SKIP)
SEARCH_BATCH = 2816    # a muscle-joint search generation: 32 candidates x 8 ICs x 11 runs
SEARCH_POPULATION = 256   # searchgen's generation: the GPU search's population
SEARCH_SPACE = "sweeps/search/muscle_joint.toml"                 # searchgen's and search's space
SEARCH_SEED0 = 1000                                              # the searches' ICs: seeds from here
SEARCH_ICS = 8                                                   # ... and how many a candidate runs


@dataclasses.dataclass(frozen=True)
class GpuSearch:
    """A committed search the items search and insectsearch resume on the device. first_s, next_s:
    seconds of a process's first generation (its compiles) and of each next one, about what they
    took on one H100 (docs/performance.md): a guess too low only cuts the last generation, which
    resumes. small_claims, small_backend: --small's search (4 candidates, 2 ICs; a CPU check)."""
    space: str
    folder: str
    backend: str
    first_s: float
    next_s: float
    small_claims: str
    small_backend: str
    population: int = SEARCH_POPULATION


GPU_SEARCHES = {
    "search": GpuSearch(SEARCH_SPACE, "analysis/results/searches/muscle_joint_gpu_h100", "mjx", 150.0, 72.0,
                        "fig3", "mjx"),
    # an insect generation: 256 x 8 x 3 runs of 60 s at 0.0025 s (1.5e8 instance-steps), one
    # engine call per chaos period of the space's 7 (about 900 runs each, 17 s at warp's 1.2e6 a
    # second at B 1024), plus a compile per period in a first generation. On the base space's
    # continuous periods one H200 did not finish a first generation in 548 s (dozens of calls).
    "insectsearch": GpuSearch("sweeps/search/insect_bounded_gpu.toml", "analysis/results/searches/insect_bounded_gpu",
                              "warp", 360.0, 150.0, "insect_nofb", "mujoco"),
}

# (label, XLA_FLAGS, sparse Jacobian, preset). MJX's 'auto' Jacobian is dense below nv = 60 (the
# muscle joint has nv = 1), so "default" is the dense one. Command buffers (CUDA graphs) replay a
# sequence of kernels with one launch: the lever if MJX's many small kernels per step are
# launch-bound; WHILE/CONDITIONAL let the graph take in loops, which otherwise send their
# predicate to the host every iteration -- the insect's contact solver (Newton and line-search
# loops in every physics step) is where that should show.
LOOPS = "--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL"
TUNING = (("default", "", False, "fig7"),
          ("jacobian sparse", "", True, "fig7"),
          ("command buffers off", "--xla_gpu_enable_command_buffer=", False, "fig7"),
          ("command buffers with loops", LOOPS, False, "fig7"),
          ("default", "", False, "fig14"),
          ("command buffers with loops", LOOPS, False, "fig14"))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--limit", type=float, default=550.0, help="seconds for the whole script")
    p.add_argument("--only", help=f"comma list of items (default all): {', '.join(ITEMS)}")
    p.add_argument("--small", action="store_true", help="tiny sizes, to check the script on a CPU")
    p.add_argument("--tuning-preset", choices=("fig7", "fig14"), help="run only this preset's TUNING settings")
    args = p.parse_args()
    out = os.environ.get("OUT")
    if not out:
        sys.exit("gpu_run: set OUT to the output directory")
    wanted = set(args.only.split(",")) if args.only else set(ITEMS)
    if wanted - set(ITEMS):
        sys.exit(f"gpu_run: unknown item(s) {', '.join(sorted(wanted - set(ITEMS)))}")
    small = args.small
    big, mid, steps = (8, 4, 12) if small else (26010, 4096, 40)
    rows, notes = [], {"devices": [str(d) for d in jax.devices()], "cpu_count": os.cpu_count()}
    print(notes, flush=True)

    def left():
        return args.limit - (time.time() - T0)

    def item(tag, need_s, fn):
        if tag not in wanted:
            return
        if left() < need_s:
            print(f"SKIP {tag}: {left():.0f} s left < {need_s:.0f}", flush=True)
            return
        t = time.time()
        try:
            rows.extend(fn() or [])
        except Exception as e:                 # record and go on: one failure must not cost the call
            traceback.print_exc()
            notes[tag + "_failed"] = f"failed: {type(e).__name__}: {str(e)[:300]}"
        notes[tag + "_s"] = time.time() - t
        print(f"--- {tag} at {time.time() - T0:.0f} s\n{format_table(rows)}", flush=True)
        with open(f"{out}/rows.json", "w") as f:
            json.dump({"rows": rows, "notes": notes}, f, indent=1, default=float)

    def cmsweep_child(label, cmd, env=None, margin=10, tails=(3000, 1500)):
        """`python -m cmsweep CMD` in its own process from the repository root, within the call's
        time left less `margin` seconds; prints its return code, seconds and output's tails."""
        t = time.time()
        p = subprocess.run([sys.executable, "-m", "cmsweep", *cmd], env=env or os.environ, cwd=ROOT,
                           capture_output=True, text=True, timeout=max(left() - margin, 1))
        seconds = time.time() - t
        print(f"{label} rc {p.returncode} {seconds:.0f} s\n{p.stdout[-tails[0]:]}{p.stderr[-tails[1]:]}", flush=True)
        return p, seconds

    # --- The items (module docstring), in the order of the item() calls at the end ---

    def grid():
        from cmsweep.config.spec import load_spec, resolve
        from cmsweep.pipeline.sweep import run_sweep
        flags = {"a": "1.5,1.6", "eps": "0.1", "ics": 4, "steps": 60} if small else {}
        # a sweep resumes the chunks its folder holds: on a warm machine the last call's grid would
        # be read back rather than timed
        shutil.rmtree("/tmp/gpu_run_grid", ignore_errors=True)
        t = time.time()
        sweep = resolve(load_spec("sweeps/fig7_full.toml"), flags)
        instances, cells, summary = run_sweep(sweep, "/tmp/gpu_run_grid", backend="mjx", chunk=4 if small else 26010,
                                              quiet=True)
        from cmsweep.reports.sweep_figures import draw_sweep
        draw_sweep("/tmp/gpu_run_grid", sweep, instances, cells, explore=False)
        notes["grid"] = summary | {"total_s": time.time() - t}
        print("GRID", json.dumps(notes["grid"], default=float), flush=True)
        cells.to_csv(f"{out}/fig7_full_cells.csv", index=False)
        for name, dest in (("fig7.png", "fig7_full.png"), ("instances.parquet", "fig7_full_instances.parquet")):
            os.replace(f"/tmp/gpu_run_grid/{name}", f"{out}/{dest}")

    def breakdown():
        notes["breakdown"] = step_breakdown(big)

    def reproduce():
        target = "/tmp/gpu_run_reproduce" if small else "analysis/results/reproduce_gpu"
        extra = ["--quick", "--claims", "fig3,fig14"] if small else []
        cmd = ["timeout", str(int(left() - 30)), sys.executable, "-m", "cmsweep", "reproduce", "--backend", "mjx",
               *extra, "--out", target]
        with open(f"{out}/reproduce_log.txt", "w") as log:
            notes["reproduce_rc"] = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)
        subprocess.call(["tar", "czf", f"{out}/reproduce.tgz", target])

    def elements():
        r = []
        for model in bench.FIBRE_MODELS:
            r += bench_numpy("mujoco", 16 if small else 4096, steps, model=model)
            r += bench_rollout([big], steps, model=model)
        return r

    def tuning():
        r = []
        for label, flags, sparse, preset in TUNING:
            if args.tuning_preset not in (None, preset):
                continue
            # the insect at the reproduction report's 32 ICs, where the cost of a step is its latency
            # (the contact solver's loops), which is what loop command buffers could cut
            batch = big if preset == "fig7" else (4 if small else 32)
            ref = f"/tmp/gpu_run_tune_{os.getpid()}_{preset}.npy"
            code = ("from analysis import gpu_run; "
                    f"gpu_run.tune_child({sparse}, {batch}, {steps}, {ref!r}, {label!r}, {preset!r})")
            res = subprocess.run([sys.executable, "-c", code], env=os.environ | {"XLA_FLAGS": flags},
                                 cwd=ROOT, capture_output=True, text=True, timeout=max(left() - 5, 1))
            found = [ln[4:] for ln in res.stdout.splitlines() if ln.startswith("ROW ")]
            if not found:
                notes[f"tuning {preset} {label}"] = f"failed (rc {res.returncode}): {res.stderr[-300:]}"
                continue
            r.append(json.loads(found[0]))
            print("TUNING", found[0], flush=True)
        return r

    def multiproc():
        grid_args = ["--preset", "fig7", "--a", "1.5:1.6:0.01" if not small else "1.5,1.6", "--eps", "0:0.5:0.1",
                     "--ics", "2", "--steps", "310" if not small else "60", "--backend", "mjx", "--chunk", "32", "--quiet"]
        base = f"/tmp/gpu_run_multiproc_{os.getpid()}"
        os.makedirs(base)
        cmd = [sys.executable, "-m", "cmsweep", "grid", *grid_args]
        t = time.time()
        with open(f"{out}/multiproc_ray.log", "w") as log:
            ray = subprocess.run(cmd + ["--ray", "local", "--out", f"{base}/ray"], stdout=log, stderr=subprocess.STDOUT,
                                 timeout=max(left() - 60, 1))
        ray_s = time.time() - t
        t = time.time()
        one = subprocess.run(cmd + ["--out", f"{base}/one"], capture_output=True, text=True)
        one_s = time.time() - t
        ok = ray.returncode == 0 and one.returncode == 0
        notes["multiproc"] = {"return_codes": [ray.returncode, one.returncode], "ray_s": ray_s, "one_process_s": one_s,
                              "compare": compare_grids(f"{base}/ray", f"{base}/one") if ok else None}
        print("MULTIPROC", notes["multiproc"], flush=True)

    def multigpu():
        n_dev = len(jax.local_devices())
        flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", os.environ.get("XLA_FLAGS", ""))
        first = os.environ.get("CUDA_VISIBLE_DEVICES", "0").split(",")[0]       # the first GPU this process sees
        envs = {"all": os.environ, "one": os.environ | {"CUDA_VISIBLE_DEVICES": first, "XLA_FLAGS": flags}}
        bench_args = (["--quick", "--steps", "12", "--sizes", f"8,{8 * n_dev}", "--skip", "reference,mujoco,lyap,elements,insect"]
                      if small else ["--steps", "40", "--sizes", f"4096,26010,{26010 * n_dev}", "--skip", "reference,mujoco,lyap,elements"])
        grid_args = ["--a", "1.5,1.6", "--eps", "0.1", "--ics", "4", "--steps", "60"] if small else []
        base = f"/tmp/gpu_run_multigpu_{os.getpid()}"
        os.makedirs(base)
        res = notes["multigpu"] = {"devices": n_dev}      # filled in as it goes: a failure keeps what ran
        for tag, env in envs.items():
            for what, cmd in (("bench", ["bench", *bench_args, "--out", f"{out}/multigpu_bench_{tag}"]),
                              ("grid", ["grid", "--spec", "sweeps/fig7_full.toml", *grid_args, "--backend", "mjx",
                                        "--quiet", "--out", f"{base}/{tag}"])):
                r, seconds = cmsweep_child(f"MULTIGPU {what} {tag}", cmd, env)
                res[f"{what}_{tag}"] = {"rc": r.returncode, "s": seconds}
            with open(f"{base}/{tag}/run.json") as f:
                res[f"grid_{tag}"]["summary"] = json.load(f)["summary"]
        res["grid_compare"] = compare_grids(f"{base}/all", f"{base}/one")
        rates = {tag: {r["batch"]: r["rate"] for r in json.load(open(f"{out}/multigpu_bench_{tag}.json"))
                       if r["workload"] == "rollout"} for tag in envs}
        res["rollout_speedup"] = {b: rates["all"][b] / rates["one"][b] for b in rates["all"] if b in rates["one"]}
        print("MULTIGPU", json.dumps(res, default=float), flush=True)

    def profile():
        k = 2 if small else PROFILE_STEPS
        path = f"/tmp/gpu_run_profile_{os.getpid()}"
        os.makedirs(path, exist_ok=True)
        code = f"from analysis import gpu_run; gpu_run.profile_child({small}, {k}, {path!r}, {out!r})"
        flags = os.environ.get("XLA_FLAGS", "") + " --xla_gpu_enable_command_buffer="
        t = time.time()
        res = subprocess.run([sys.executable, "-c", code], env=os.environ | {"XLA_FLAGS": flags.strip()}, cwd=ROOT,
                             capture_output=True, text=True, timeout=max(left() - 60, 1))
        print(f"PROFILE child rc {res.returncode} {time.time() - t:.0f} s\n{res.stdout[-6000:]}{res.stderr[-3000:]}",
              flush=True)
        got = notes["profile"] = {"child_rc": res.returncode, "child_s": time.time() - t}
        if os.path.exists(f"{out}/profile.json"):
            with open(f"{out}/profile.json") as f:
                got["child"] = json.load(f)
        if os.environ.get("GPU_RUN_PROFILE_DEFAULT_FLAGS"):     # the same programs with CUDA graphs (two more compiles)
            got["default_flags"] = profile_timings(small, k)
        got["step_cost"] = bench.step_cost(8 if small else big)
        got["copy_bandwidth"] = copy_bandwidth(2**20 if small else 2**28)
        print("PROFILE", json.dumps({key: v for key, v in got.items() if key != "child"}, default=float), flush=True)

    def mjwarp():
        r = []
        res = notes["mjwarp"] = {}
        search = 8 if small else SEARCH_BATCH
        with_tangent = not os.environ.get("GPU_RUN_NO_TANGENT")     # the exponent's rows: mjx's jvp, warp's twin
        skip = "reference,mujoco-open,elements,lyap,analyse,insect" + ("" if with_tangent else ",tangent")
        for tag, sizes, more in ((f"{big}", f"{search},{big}", ""), (f"{search}", f"{search}", ",tangent")):
            fast = f"{out}/fastest_{tag}.json"
            cmd = ["bench", "--steps", str(steps), "--sizes", sizes, "--skip", skip + more,
                   "--out", f"{out}/mjwarp_bench_{tag}"]
            p, seconds = cmsweep_child(f"MJWARP bench {tag}", cmd, os.environ | {"CMSWEEP_FASTEST": fast},
                                       tails=(5000, 3000))
            res[tag] = {"rc": p.returncode, "s": seconds, "cmd": " ".join(["-m", "cmsweep", *cmd])}
            if os.path.exists(fast):
                with open(fast) as f:
                    res[tag]["fastest"] = json.load(f)
            if os.path.exists(f"{out}/mjwarp_bench_{tag}.json"):
                with open(f"{out}/mjwarp_bench_{tag}.json") as f:
                    r += [row | {"bench": tag} for row in json.load(f)]
        if with_tangent:
            r += bench_rollout([big], steps, tangent=True, impl="warp")     # the grid's exponent on warp: the twin
        return r

    def gridwarp():
        res = notes["gridwarp"] = {}
        base = f"/tmp/gpu_run_gridwarp_{os.getpid()}"
        os.makedirs(base)
        grid_args = ["--a", "1.5,1.6", "--eps", "0.1", "--ics", "2", "--steps", "60"] if small else []
        for backend in ("warp", "mjx"):
            cmd = ["grid", "--spec", "sweeps/fig7_full.toml", *grid_args, "--backend", backend, "--no-explore", "--quiet",
                   "--out", f"{base}/{backend}"]
            p, seconds = cmsweep_child(f"GRIDWARP {backend}", cmd, tails=(2000, 2000))
            res[backend] = {"rc": p.returncode, "s": seconds}
            if os.path.exists(f"{base}/{backend}/run.json"):
                with open(f"{base}/{backend}/run.json") as f:
                    res[backend]["summary"] = json.load(f)["summary"]
        res["compare"] = compare_grids(f"{base}/warp", f"{base}/mjx")
        print("GRIDWARP", json.dumps(res, default=float), flush=True)

    def analysescale():
        """analysis.analyse_scale in its own process (its thread pools and worker processes)."""
        cmd = [sys.executable, "-m", "analysis.analyse_scale", "--out", f"{out}/analyse_scale.json"]
        cmd += ["--runs", "512", "--threads", "1,2", "--processes", "2"] if small else []
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=max(left() - 5, 1))
        print(f"ANALYSESCALE rc {p.returncode}\n{p.stdout[-3000:]}{p.stderr[-1500:]}", flush=True)

    def callsize():
        # the muscle joint at two search-call sizes; the askew and disproportionate bodies at their
        # calls' sizes in a generation, and the union body at the three 310-step bodies' 20,480 runs
        # (its 28 fibres stepped whether they pull or not): what their one call costs a physics step
        # against their three calls (the muscle joint's the one at 10,240)
        models = ("muscle_joint", "muscle_joint", "muscle_joint_askew", "muscle_joint_disproportionate", "muscle_joint_union")
        sizes, n_steps, together = ((8, 16, 8, 8, 32), 2, 3) if small else ((2048, 10240, 8192, 2048, 20480), 20, 3)
        batches = list(zip(models, sizes))
        res = notes["callsize"] = {"chaos_steps": n_steps}
        sync = f"/tmp/gpu_run_callsize_{os.getpid()}"
        os.makedirs(sync)

        def children(n, batch_list, flags, tag):
            code = lambda i: ("from analysis import gpu_run; "
                              f"gpu_run.callsize_child({batch_list!r}, {n_steps}, {sync!r}, {tag!r}, {i}, {n})")
            procs = [subprocess.Popen([sys.executable, "-c", code(i)], env=os.environ | {"XLA_FLAGS": flags}, cwd=ROOT,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(n)]
            got = []
            for p in procs:
                o, e = p.communicate(timeout=max(left() - 5, 1))
                got += [json.loads(ln[5:]) for ln in o.splitlines() if ln.startswith("CALL ")]
                if p.returncode:
                    res[f"{tag}_failed"] = f"rc {p.returncode}: {e[-300:]}"
            for g in got:
                print("CALLSIZE", json.dumps(g), flush=True)
            return got

        for tag, flags, which in (("default", os.environ.get("XLA_FLAGS", ""), batches), ("loops", LOOPS, batches[:2])):
            res[tag] = children(1, which, flags, tag)
        res["together"] = children(together, batches[:1], os.environ.get("XLA_FLAGS", ""), "together")

    def searchgen(backend="mjx"):
        notes["searchgen" if backend == "mjx" else f"searchgen_{backend}"] = search_generation_stages(
            4 if small else SEARCH_POPULATION, 2 if small else 8, left, steps=200 if small else None, backend=backend)

    def gpu_search(name):
        notes[name] = resume_gpu_search(GPU_SEARCHES[name], out, left, small)

    item("warpcause", 60, lambda: notes.update(warpcause=warp_causes(8 if small else 2048, 2 if small else 40)))
    item("callsize", 90, callsize)
    item("search", 200, lambda: gpu_search("search"))
    item("searchgen", 60, searchgen)
    item("searchwarp", 60, lambda: searchgen("warp"))
    item("insectsearch", 300, lambda: gpu_search("insectsearch"))
    item("grid", 120, grid)
    item("lyap", 30, lambda: bench_lyap([64] if small else [8192, 32768, 65536]))
    item("analysescale", 60, analysescale)
    item("analyse", 40, lambda: bench_analyse_rows([32] if small else [SEARCH_BATCH, 26010]))
    item("mujoco", 40, lambda: bench_numpy("mujoco", 16 if small else 4096, steps))
    item("tangent", 60, lambda: bench_rollout([big], steps, tangent=True))
    item("insect", 100, lambda: bench_numpy("mujoco", 4 if small else 1024, steps, "fig14")
         + bench_rollout([mid], steps, preset="fig14"))
    item("rollout", 90, lambda: bench_rollout([4, mid, big] if small else [1024, mid, big], steps))
    item("bigbatch", 70, lambda: bench_rollout([16, 32] if small else [65536, 262144], steps))
    item("breakdown", 60, breakdown)
    item("reproduce", 150, reproduce)
    item("elements", 120, elements)
    item("cost", 30, lambda: notes.update(step_cost=bench.step_cost(64 if small else 4096)))
    item("multiproc", 60, multiproc)
    item("tuning", 90, tuning)
    item("multigpu", 300, multigpu)
    item("profile", 120, profile)
    item("mjwarp", 150, mjwarp)
    item("gridwarp", 150, gridwarp)
    print("DONE", f"{time.time() - T0:.0f} s", json.dumps(notes, default=float), flush=True)


# --- Helpers of the items, each run in this process or a child process ---

# search: the GPU search, resumed for the time left

def resume_gpu_search(search, out, left, small):
    """search, insectsearch: go on with the committed GpuSearch `search` (copied to /tmp, which a
    warm machine keeps between calls, or taken from there where it holds more generations; a new
    one where nothing is committed) for the generations the time left allows, in a child process
    stopped at the limit (the search resumes after its last whole generation), then copied to
    OUT/searches/. --small: a new search of 4 candidates on 2 ICs and one claim (a CPU check)."""
    import pandas as pd
    name = pathlib.Path(search.folder).name + ("_small" if small else "")
    work = pathlib.Path("/tmp/gpu_run_" + name)
    src = ROOT / search.folder

    def done(d):
        return len(pd.read_parquet(d / "candidates.parquet")) if (d / "candidates.parquet").exists() else 0
    if not small and src.exists() and done(src) > done(work):
        shutil.rmtree(work, ignore_errors=True)
        shutil.copytree(src, work)
    before = done(work)
    population, first, per_generation, n_seeds, backend = (4, 60.0, 60.0, 2, search.small_backend) if small else \
        (search.population, search.first_s, search.next_s, 8, search.backend)
    budget = before + population * (1 + max(0, int((left() - 30 - first) // per_generation)))
    cmd = [sys.executable, "-m", "cmsweep", "search", "--space", search.space, "--population", str(population),
           "--budget", str(budget), "--seeds", f"{SEARCH_SEED0}:{SEARCH_SEED0 + n_seeds}", "--backend", backend,
           "--out", str(work)] + (["--claims", search.small_claims] if small else [])
    t = time.time()
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=max(left() - 20, 1))
        rc, log = p.returncode, p.stdout + p.stderr
    except subprocess.TimeoutExpired as e:
        text = [x.decode() if isinstance(x, bytes) else (x or "") for x in (e.stdout, e.stderr)]
        rc, log = "cut at the limit", "".join(text)
    lines = [line for line in log.splitlines() if line.startswith(("search:", "wrote", "search "))]
    print("SEARCH", *lines, sep="\n", flush=True)
    shutil.copytree(work, f"{out}/searches/{name}", dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.png"))
    return {"cmd": " ".join(cmd[1:]), "rc": rc, "s": time.time() - t, "candidates_before": before,
            "candidates_after": done(work), "log": lines}


# searchgen and warpcause: what runs beside a timed call, and the CUDA graphs warp captures

@contextlib.contextmanager
def busy_thread(switch_s):
    """A thread of this process counting in pure Python (it holds the GIL but for the forced
    switches), with a warp rollout's switch interval (engine.mjx.WARP_SWITCH_S) set to switch_s."""
    import threading

    from cmsweep.engine import mjx as engine_mjx
    stop, saved = threading.Event(), engine_mjx.WARP_SWITCH_S

    def count():
        n = 0
        while not stop.is_set():
            n += 1
    engine_mjx.WARP_SWITCH_S = switch_s
    thread = threading.Thread(target=count)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
        engine_mjx.WARP_SWITCH_S = saved


def warp_graph_captures():
    """A function giving the CUDA graphs warp has captured in this process since this call. warp's
    JAX callables capture a graph of a call's kernels and replay it for the same buffer addresses
    (GraphMode.WARP, MJX's default on a GPU), keeping the last JAX_CALLABLE_DEFAULT_GRAPH_CACHE_MAX
    (32) per callable: a call whose physics steps see more address sets than that captures again
    at every step. Counted by warp.ScopedCapture's entries (none on a CPU, which captures nothing)."""
    import warp as wp
    count = [0]
    plain = getattr(wp.ScopedCapture, "_uncounted", wp.ScopedCapture)

    class Counted(plain):
        _uncounted = plain

        def __enter__(self):
            count[0] += 1
            return super().__enter__()
    wp.ScopedCapture = Counted
    return lambda: count[0]


@contextlib.contextmanager
def warp_graph_caches_unbounded():
    """Every registered warp JAX callable keeps all its captured graphs inside the block."""
    from warp._src.jax import ffi
    saved = {key: c.graph_cache_max for key, c in ffi._FFI_CALLABLE_REGISTRY.items()}
    for c in ffi._FFI_CALLABLE_REGISTRY.values():
        c.graph_cache_max = None
    try:
        yield
    finally:
        for key, c in ffi._FFI_CALLABLE_REGISTRY.items():
            c.graph_cache_max = saved.get(key, ffi.JAX_CALLABLE_DEFAULT_GRAPH_CACHE_MAX)


@contextlib.contextmanager
def busy_processes(nices):
    """A process per core and per entry of `nices`, each counting in pure Python at its nice
    value, as a search's host workers (cmsweep.processes: the judging pool at BESIDE_NICE, the
    rest states' at BEHIND_NICE) keep the cores busy beside its engine calls."""
    from cmsweep import processes
    procs = [subprocess.Popen([sys.executable, "-c", f"import os; os.nice({nice})\nwhile True: pass"])
             for nice in nices for _ in range(processes.cores())]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


# searchgen: one search generation, stage by stage

def search_generation_stages(population, n_seeds, left, steps=None, backend="mjx"):
    """searchgen: where one search generation's time goes (module docstring). steps, if given,
    shortens every claim's runs (a CPU check of the script)."""
    from cmsweep.experiments import evaluate as ev
    from cmsweep.experiments import search as se
    from cmsweep.experiments.claims import CLAIMS
    from cmsweep.experiments.space import load_space
    from cmsweep.model.params import variants
    space = load_space(SEARCH_SPACE)
    claims = [c for c in CLAIMS if c.key in space.claims]
    if steps:
        claims = [dataclasses.replace(c, steps=steps) for c in claims]
    opt = se.make_optimiser(space, population, 0)
    first = se.ask_generation(opt, space, population, 0, 0)[1]      # compiles
    following = se.ask_generation(opt, space, population, 0, 1)[1]  # new candidates, same shapes
    # GPU_RUN_SEARCHGEN_UNITE=1: the union's call on a CPU too (a check of the script); None:
    # evaluate's own choice
    united = True if os.environ.get("GPU_RUN_SEARCHGEN_UNITE") else None
    # (tag, candidates, evaluate's unite): the next generation's candidates first with each body its
    # own call (where the search would unite them), then as the search runs them
    generations = [("first", first, united)]
    if not os.environ.get("GPU_RUN_SEARCHGEN_FIRST_ONLY"):    # else the calls replayed are the first's, compiled
        if united or ev.unites(backend):
            generations.append(("next, bodies apart", following, False))
        generations.append(("next", following, united))
    calls, args_of_calls, real = [], [], ev.simulate
    captures = warp_graph_captures() if backend == "warp" else (lambda: 0)

    def timed(body, setup, params, backend, **kw):
        args_of_calls.append((body, setup, params, backend, kw))
        trace, record = timed_call(real, captures, (body, setup, params, backend, kw))
        calls.append(record | {"loops": [list(v) for v in variants(setup)], "members": list(setup.members),
                               "pad_to": kw.get("pad_to"),
                               "since_start_s": time.time() - started[0]})
        print("SEARCHGEN call", json.dumps(calls[-1]), flush=True)     # as it goes: a cut call keeps these
        return trace

    evaluated = [0.0]                      # when evaluate returned: its claims judged (the rest states may still run)
    real_evaluate = se.evaluate
    unite = [None]                         # this generation's

    def timed_evaluate(*a, **kw):
        out = real_evaluate(*a, **kw, unite=unite[0])
        evaluated[0] = time.time() - started[0]
        return out

    judge = se.generation_judge(space, claims, list(range(SEARCH_SEED0, SEARCH_SEED0 + n_seeds)), backend)   # as the search judges
    ev.simulate, se.evaluate = timed, timed_evaluate
    started = [time.time()]
    res = {"population": population, "seeds": n_seeds, "claims": len(claims), "host_cores": os.cpu_count()}
    try:
        args_by_tag = {}
        for tag, generation, choice in generations:
            unite[0] = choice
            calls.clear()
            args_of_calls.clear()
            started[0] = t = time.time()
            judge(generation)
            total = time.time() - t
            sim = sum(c["s"] for c in calls)
            # the host's work (instance models, predicates) runs beside the calls: what is left of it is
            # the time before the first call (its body's models) and after the last (the last claims' judging)
            before = calls[0]["since_start_s"] - calls[0]["s"] if calls else 0.0
            after = total - calls[-1]["since_start_s"] if calls else 0.0
            # after the last call: the last claims' judging (until evaluate returns), then the wait
            # for the rest states' multipliers
            res[tag] = {"total_s": total, "simulate_s": sim, "before_first_call_s": before,
                        "after_last_call_s": after, "between_calls_s": total - sim - before - after,
                        "judged_after_last_call_s": evaluated[0] - calls[-1]["since_start_s"] if calls else 0.0,
                        "rest_states_after_judged_s": total - evaluated[0], "calls": list(calls)}
            print("SEARCHGEN", tag, json.dumps({k: v for k, v in res[tag].items() if k != "calls"}, default=str),
                  flush=True)
            args_by_tag[tag] = list(args_of_calls)
        res |= replay_calls(real, captures, replay_plan(backend, args_by_tag[generations[-1][0]],
                                                         args_by_tag.get("next, bodies apart")), left)
    finally:
        ev.simulate, se.evaluate = real, real_evaluate
    return res


def timed_call(simulate, captures, call):
    """(trace, record) of simulate(*call): its body, batch, chaos steps, seconds and the CUDA graphs
    warp captured in it (captures: warp_graph_captures' function)."""
    body, setup, params, backend, kw = call
    t, n = time.time(), captures()
    trace = simulate(body, setup, params, backend, **kw)      # NumPy arrays: the device work is done
    return trace, {"model": setup.model, "batch": len(params), "steps": setup.n_steps, "s": time.time() - t,
                   "graph_captures": captures() - n}


def replay_plan(backend, calls, apart=None):
    """The replays after the generations, [(tag, calls, context)] in their order: the last
    generation's `calls` with nothing else of the search running (its judging and rest-state
    workers idle), their own cost; the same candidates' calls with the bodies apart (`apart`,
    where they ran so), alone too, right after, so that a call cut at its limit keeps the pair;
    on warp the last calls with its graph caches unbounded; then beside processes as busy as the
    search's two pools (a core each), without their work."""
    from cmsweep.processes import BEHIND_NICE, BESIDE_NICE
    plan = [("alone", calls, contextlib.nullcontext())]
    plan += [("bodies apart, alone", apart, contextlib.nullcontext())] if apart else []
    plan += [("warp graph caches unbounded", calls, warp_graph_caches_unbounded())] if backend == "warp" else []
    return plan + [("beside busy processes", calls, busy_processes((BESIDE_NICE, BEHIND_NICE)))]


def replay_calls(simulate, captures, plan, left):
    """Engine calls again, one after another, for each (tag, calls, context) of `plan`
    (replay_plan): {tag: [record per call]}, cut where under 60 s are left."""
    res = {}
    for tag, calls, beside in plan:
        res[tag] = []
        with beside:
            for call in calls:
                if left() < 60:
                    break
                res[tag].append(timed_call(simulate, captures, call)[1])
                print("SEARCHGEN", tag, json.dumps(res[tag][-1]), flush=True)
    return res


# gridwarp, multigpu, tuning: two runs of one sweep compared, and one tuning setting in its own process

def compare_grids(dir_a, dir_b):
    """How far two runs of one sweep agree: tables equal, and where not, in how many instances and
    by how much (chaos makes any float32 rounding difference the size of the motion)."""
    import numpy as np
    import pandas as pd

    a, b = (pd.read_parquet(f"{d}/instances.parquet") for d in (dir_a, dir_b))
    ca, cb = (pd.read_parquet(f"{d}/cells.parquet") for d in (dir_a, dir_b))
    floats = [c for c in a.columns if a[c].dtype.kind == "f"]
    same = np.all([(a[c] == b[c]) | (a[c].isna() & b[c].isna()) for c in floats], axis=0)
    return {"instances": len(a), "instances_equal": bool(a.equals(b)), "cells_equal": bool(ca.equals(cb)),
            "instances_all_floats_equal": int(same.sum()),
            "order_class_agree": float((a["order_class"] == b["order_class"]).mean()),
            "ordered_agree": float((a["ordered"] == b["ordered"]).mean()),
            "max_abs_diff_lyap_max": float(np.nanmax(np.abs(a["lyap_max"] - b["lyap_max"]))),
            "diverged": [int(a["diverged"].sum()), int(b["diverged"].sum())]}


def tune_child(sparse, batch, n_steps, ref_path, label, preset="fig7"):
    """One TUNING setting in this (child) process: print 'ROW {json}' with the preset's rollout's
    rate at `batch` over n_steps, and max |x, y| after one chaos step against the default run's
    (saved at ref_path). One step: over many, chaos grows any rounding difference to the size of
    the motion (0.3 m by 40 steps on the H100), so only bitwise equality would mean anything."""
    import mujoco
    import numpy as np

    from cmsweep.engine import simulate
    from cmsweep.config.presets import PRESETS
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup
    from cmsweep.reports.bench import bench_rollout

    e = PRESETS[preset]
    body = load_body(e.model)
    if sparse:       # before anything compiles: the cached Body is this process's own
        body.mj_model.opt.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    row = bench_rollout([batch], n_steps, preset=preset)[0]
    xy = simulate(body, Setup(body.name, e.rule, e.sensor, 1),
                  [e.params(s, body.n_elements) for s in range(batch)], "mjx").xy
    if not os.path.exists(ref_path):
        np.save(ref_path, xy)
    row["max_dxy_one_step_vs_default"] = float(np.nanmax(np.abs(xy - np.load(ref_path))))
    row["workload"] += f" [{label}]"
    print("ROW", json.dumps(row, default=float), flush=True)


# warpcause and callsize: the muscle joint's Fig. 3 loop at a search call's size (warpcause also with a search's body fields)

def search_like_batch(batch, steps, model=None):
    """(body, setup, plain params, params with body fields drawn from SEARCH_SPACE's first
    generation) of Fig. 3's loop at `batch` runs over `steps` chaos steps, on Fig. 3's body or
    `model` (one of its variants): as in a search, each drawn candidate runs on SEARCH_ICS initial
    conditions, so the batch holds batch / SEARCH_ICS instance models (one MuJoCo compile each)."""
    from cmsweep.config.presets import PRESETS
    from cmsweep.experiments import search as se
    from cmsweep.experiments.evaluate import split_key
    from cmsweep.experiments.space import load_space
    from cmsweep.model.body import load_body
    from cmsweep.model.params import Setup

    e = PRESETS["fig3"]
    body = load_body(model or e.model)
    setup = Setup(body.name, e.rule, e.sensor, steps)
    plain = [e.params(SEARCH_SEED0 + s % SEARCH_ICS, body.n_elements) for s in range(batch)]
    space = load_space(SEARCH_SPACE)
    n = max(8, -(-batch // SEARCH_ICS))      # candidates drawn (CatCMA needs a few); the first batch / SEARCH_ICS run
    drawn = se.ask_generation(se.make_optimiser(space, n, 0), space, n, 0, 0)[1]
    fielded = [dataclasses.replace(p, body={name: v for k, v in drawn[i // SEARCH_ICS].items()
                                            for scope, name in [split_key(k)] if scope == "body"})
               for i, p in enumerate(plain)]
    return body, setup, plain, fielded


def callsize_child(batches, steps, sync, tag, index, together):
    """One process of the callsize item: for each (model, batch) of `batches`, compile and run the
    search-like rollout once, then (after all `together` processes of this tag are ready: files
    in `sync`) time one run; print 'CALL {json}' per batch."""
    from cmsweep.engine import mjx as engine_mjx
    from cmsweep.model.params import stack

    for model, batch in batches:
        body, setup, plain, _ = search_like_batch(batch, steps, model)
        rollout = engine_mjx.make_rollout(body, setup)
        args = (stack(plain),)
        t = time.perf_counter()
        rollout(*args)
        first_s = time.perf_counter() - t
        ready = pathlib.Path(sync, f"{tag}_{batch}_{index}")
        ready.touch()
        while len(list(pathlib.Path(sync).glob(f"{tag}_{batch}_*"))) < together:
            time.sleep(0.01)
        t = time.perf_counter()
        rollout(*args)
        s = time.perf_counter() - t
        physics = steps * body.substeps
        print("CALL " + json.dumps({"tag": tag, "model": body.name, "process": index, "of": together, "batch": batch,
                                    "first_s": first_s,
                                    "s": s, "ms_a_physics_step": s / physics * 1e3}), flush=True)


def warp_causes(batch, steps):
    """ms a physics step of the muscle joint on warp in four settings (module docstring)."""
    from cmsweep.engine import mjx as engine_mjx
    from cmsweep.model import body_fields
    from cmsweep.model.params import stack
    from cmsweep.processes import BESIDE_NICE

    body, setup, plain, fielded = search_like_batch(batch, steps)
    rollout = engine_mjx.make_rollout(body, setup, impl="warp")
    captures = warp_graph_captures()

    out = {"batch": batch, "chaos_steps": steps, "physics_steps": steps * body.substeps}
    runs = {name: (stack(params), body_fields.keys(body, params)) for name, params in (("plain", plain), ("fielded", fielded))}
    for args in runs.values():
        rollout(*args)                                      # compiles each batch's program once
    for label, which, beside in (("as compiled", "plain", contextlib.nullcontext()),
                                 ("body fields", "fielded", contextlib.nullcontext()),
                                 ("beside a Python thread, 5 ms switch", "plain", busy_thread(0.005)),
                                 ("beside a Python thread, WARP_SWITCH_S", "plain", busy_thread(engine_mjx.WARP_SWITCH_S)),
                                 ("beside busy processes at BESIDE_NICE", "plain", busy_processes((BESIDE_NICE,)))):
        with beside:
            t, n = time.perf_counter(), captures()
            rollout(*runs[which])
            out[label] = (time.perf_counter() - t) / out["physics_steps"] * 1e3
            out[label + ", graph captures"] = captures() - n
        print(f"WARPCAUSE {label}: {out[label]:.3f} ms a physics step, {captures() - n} graph captures", flush=True)
    return out


# breakdown: where one chaos step's time goes

def step_breakdown(batch, n=20):
    """ms per batched physics step of the Fig. 7 body by part, in a scan of n steps."""
    import jax.numpy as jnp
    import numpy as np

    from cmsweep.engine import mjx_physics as physics
    from cmsweep.engine._mjx import mjx
    from cmsweep.model.body import load_body
    from cmsweep.engine.mjx import initial_data

    body = load_body("muscle_joint")
    mx = mjx.put_model(body.mj_model)
    d = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), initial_data(mx))
    d = d.replace(ctrl=jnp.asarray(np.random.default_rng(0).uniform(0, 1, (batch, body.mj_model.nu)), jnp.float32))
    out = {}
    for name, f, unroll in (("forward", mjx.forward, 1), ("mjx.step", mjx.step, 1),
                            ("physics.step", physics.step, 1), ("physics.step unroll 4", physics.step, 4)):
        def run(d, f=f, unroll=unroll):
            with jax.default_matmul_precision("highest"):
                return jax.lax.scan(lambda c, _: (jax.vmap(lambda x: f(mx, x))(c), None), d, None,
                                    length=n, unroll=unroll)[0]
        t = time.perf_counter()
        exe = jax.jit(run).lower(d).compile()
        compile_s = time.perf_counter() - t
        jax.block_until_ready(exe(d))
        t = time.perf_counter()
        jax.block_until_ready(exe(d))
        out[name] = {"ms_per_step": (time.perf_counter() - t) / n * 1e3, "compile_s": compile_s}
        print("BREAKDOWN", name, out[name], flush=True)
    return {"batch": batch, **out}


# profile: a device profile of one chunk of the full grid, with XLA's cost analysis

def _grid_chunk(small, n_steps):
    """(body, setup at n_steps chaos steps, the stacked Params) of the full Fig. 7 grid's one chunk
    (sweeps/fig7_full.toml: 26,010 instances; with small its first 8)."""
    import dataclasses

    from cmsweep.config.spec import load_spec, resolve
    from cmsweep.model.body import load_body
    from cmsweep.model.params import stack

    sweep = resolve(load_spec("sweeps/fig7_full.toml"), {})
    body = load_body(sweep.setup.model, sweep.setup.tc)
    _, params = sweep.instances(body.n_elements)
    return body, dataclasses.replace(sweep.setup, n_steps=n_steps), stack(params[:8] if small else params)


def _rollout_programs(small, n_steps):
    """(body, {tangent: (compiled rollout, its arguments, compile seconds)}) of the grid's chunk, compiled
    as engine.mjx does (the same jit(vmap(scan)) function) but kept whole, for its HLO and cost."""
    from cmsweep.engine import mjx as engine
    from cmsweep.engine._mjx import mjx

    body, setup, batch = _grid_chunk(small, n_steps)
    dev = jax.local_devices()[0]
    mx = jax.device_put(mjx.put_model(body.mj_model), dev)
    args = (mx,) + jax.device_put(jax.tree_util.tree_map(np.asarray, (batch, ((), None))), dev)
    out = {}
    for tangent in (True, False):
        t = time.perf_counter()
        compiled = engine._compiled(body, setup, tangent).lower(*args).compile()
        out[tangent] = (compiled, args, time.perf_counter() - t)
    return body, out


def _wall(compiled, args, repeats=2):
    jax.block_until_ready(compiled(*args))                # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t)
    return min(times)


def profile_timings(small, n_steps):
    """Wall seconds of the profiled programs with this process's flags (the default: CUDA graphs),
    and per physics step of the batch."""
    body, programs = _rollout_programs(small, n_steps)
    res = {}
    for tangent, (compiled, args, compile_s) in programs.items():
        wall = _wall(compiled, args)
        phys = n_steps * body.substeps
        res["tangent" if tangent else "no_tangent"] = {"compile_s": compile_s, "wall_s": wall,
                                                       "ms_per_physics_step": wall / phys * 1e3,
                                                       "instance_steps_per_s": len(args[1].u0) * phys / wall}
    return res


def copy_bandwidth(n):
    """GB/s of a device copy (x * 1.5: n float32 read and written), counting bytes read and written."""
    import jax.numpy as jnp
    x = jnp.ones((n,), jnp.float32)
    f = jax.jit(lambda x: x * 1.5)
    wall = _wall(f.lower(x).compile(), (x,), repeats=5)
    return {"bytes": 8 * n, "s": wall, "GB_per_s": 8 * n / wall / 1e9}


_INSTRUCTION = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=\s")


def _hlo_metadata(text):
    """{instruction name, and its kernel-name form: op_name (the JAX name stack; "" for an
    instruction without metadata)} from a compiled module's HLO text (its metadata names source
    lines only by stack-frame ids)."""
    meta = {}
    for line in text.splitlines():
        m = _INSTRUCTION.match(line)
        if not m:
            continue
        op = re.search(r'metadata=\{[^}]*op_name="([^"]*)"', line)
        meta[m.group(1)] = op.group(1) if op else ""
        meta.setdefault(re.sub(r"[^\w]", "_", m.group(1)), meta[m.group(1)])
    return meta


# parts of a chaos step by the op's JAX name stack: MJX's named scopes first (the first match counts)
STAGES = (("forward/solve", "constraint solver"),
          ("forward/fwd_position", "position: kinematics, inertia, collision, constraint rows"),
          ("forward/fwd_velocity", "velocity: passive forces, RNE"), ("forward/fwd_actuation", "actuation (muscles)"),
          ("forward/fwd_acceleration", "smooth acceleration"), ("forward/", "forward: sensors"),
          ("_advance", "integration (_advance)"))
CONTAINERS = ("while", "conditional", "call")      # host-side thunks that hold other ops' events (CPU)


def _part(op_name):
    """The part of the rollout an op belongs to (STAGES, then its loop depth in the scan)."""
    if op_name is None:
        return "not in the HLO text"
    if not op_name:
        return "no metadata (ops XLA added: loop-carry copies, rewritten dots)"
    if "forward/solve" in op_name:          # the solver's setup, its iterations, the line search inside them
        depth = op_name.split("forward/solve", 1)[1].count("while/body")
        return {0: "constraint solver: setup", 1: "constraint solver: iterations"}.get(depth, "constraint solver: line search")
    for key, name in STAGES:
        if key in op_name:
            return name
    depth = op_name.count("while/body")
    return {0: "outside the scan", 1: "per chaos step: chaos update, sensors, tangent renormalisation"}.get(
        depth, "per physics step: cmsweep's step outside forward (muscle term, Cholesky, contact flag)")


DERIVED = {"XLA Modules", "XLA Ops", "Steps", "Framework Ops", "TensorFlow Ops", "TensorFlow Name Scope", "Source code",
           "python", "Launch Stats", "XLA TraceMe"}


def summarise_profile(xplane, meta, physics_steps, top=40):
    """Device time per HLO op and per part (_part) of one profiled call, from its xplane file."""
    from collections import defaultdict

    from jax.profiler import ProfileData

    data = ProfileData.from_file(xplane)
    planes = [p for p in data.planes if p.name.startswith("/device:GPU")] or \
             [p for p in data.planes if p.name.startswith("/host:CPU")]
    per_op, memcpy, used, sample = defaultdict(lambda: [0.0, 0]), defaultdict(lambda: [0.0, 0]), set(), []
    all_lines = {p.name: [ln.name for ln in p.lines] for p in data.planes}
    first, last = float("inf"), 0.0
    for plane in planes:
        streams = [ln for ln in plane.lines if ln.name.startswith("Stream")] or \
                  [ln for ln in plane.lines if ln.name not in DERIVED]
        for ln in streams:
            for e in ln.events:
                stats = dict(e.stats)
                if len(sample) < 6:
                    sample.append({"plane": plane.name, "line": ln.name, "name": e.name, "ns": e.duration_ns,
                                   "stats": {k: str(v)[:200] for k, v in stats.items()}})
                op = stats.get("hlo_op")
                if op is None:
                    for v in stats.values():
                        m = re.search(r"hlo_op=([\w.\-]+)", str(v))
                        if m:
                            op = m.group(1)
                            break
                low = e.name.lower()
                if "memcpy" in low or "memset" in low or "memcpy_details" in stats:
                    memcpy[e.name][0] += e.duration_ns
                    memcpy[e.name][1] += 1
                    continue
                if plane.name.startswith("/host") and (op is None or op.split(".")[0] in CONTAINERS):
                    continue
                used.add(f"{plane.name} {ln.name}")
                key = op or e.name
                per_op[key][0] += e.duration_ns
                per_op[key][1] += 1
                first, last = min(first, e.start_ns), max(last, e.start_ns + e.duration_ns)
    total = sum(v[0] for v in per_op.values())
    parts, counts, ops = defaultdict(float), defaultdict(int), []
    for key, (ns, count) in per_op.items():
        op_name = meta.get(key, meta.get(re.sub(r"[^\w]", "_", key)))
        part = _part(op_name)
        parts[part] += ns
        counts[part] += count
        ops.append({"op": key, "ns": ns, "launches": count, "share": ns / total if total else float("nan"),
                    "part": part, "op_name": (op_name or "")[-200:]})
    ops.sort(key=lambda o: -o["ns"])
    launches = sum(v[1] for v in per_op.values())
    return {"device_kernel_ms": total / 1e6, "kernel_launches": launches, "distinct_ops": len(per_op),
            "span_ms": (last - first) / 1e6 if launches else float("nan"),
            "kernel_us_per_physics_step": total / 1e3 / physics_steps, "launches_per_physics_step": launches / physics_steps,
            "memcpy": {k: {"ms": v[0] / 1e6, "count": v[1], "per_physics_step": v[1] / physics_steps}
                       for k, v in memcpy.items()},
            "parts": {k: {"ms": v / 1e6, "share": v / total, "launches_per_physics_step": counts[k] / physics_steps}
                      for k, v in sorted(parts.items(), key=lambda kv: -kv[1])},
            "unmatched_ops": sum(1 for o in ops if o["op"] not in meta and re.sub(r"[^\w]", "_", o["op"]) not in meta),
            "top_ops": ops[:top], "lines_used": sorted(used)[:20], "lines": all_lines, "sample_events": sample}


def profile_child(small, n_steps, path, out):
    """The `profile` item's child (command buffers off, set by the parent): for the grid's chunk with
    and without the tangent, compile, time, trace one call with jax.profiler and summarise it into
    OUT/profile.json; the xplane files and HLO texts go to OUT/profile_raw.tar.xz."""
    import glob
    import tarfile

    body, programs = _rollout_programs(small, n_steps)
    res = {"devices": [str(d) for d in jax.devices()], "n_steps": n_steps, "substeps": body.substeps,
           "xla_flags": os.environ.get("XLA_FLAGS", ""), "stages": [list(p) for p in STAGES]}
    raw = []
    for tangent, (compiled, args, compile_s) in programs.items():
        tag = "tangent" if tangent else "no_tangent"
        batch = len(args[1].u0)
        phys = n_steps * body.substeps
        wall = _wall(compiled, args)
        cost = compiled.cost_analysis()
        cost = cost[0] if isinstance(cost, (list, tuple)) else cost
        text = compiled.as_text()
        hlo = f"{path}/{tag}.hlo.txt"
        with open(hlo, "w") as f:
            f.write(text)
        trace_dir = f"{path}/{tag}"
        jax.profiler.start_trace(trace_dir)
        t = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        traced = time.perf_counter() - t
        jax.profiler.stop_trace()
        xplane = sorted(glob.glob(f"{trace_dir}/**/*.xplane.pb", recursive=True))[-1]
        raw += [hlo, xplane]
        res[tag] = {"batch": batch, "physics_steps": phys, "compile_s": compile_s, "wall_s": wall,
                    "ms_per_physics_step": wall / phys * 1e3, "instance_steps_per_s": batch * phys / wall,
                    "traced_wall_s": traced, "hlo_instructions": text.count("\n"),
                    "cost_whole_call": {k: float(v) for k, v in cost.items() if k in ("flops", "bytes accessed",
                                                                                       "transcendentals")},
                    "profile": summarise_profile(xplane, _hlo_metadata(text), phys)}
        p = res[tag]["profile"]
        print(f"PROFILE {tag}: wall {wall:.3f} s ({wall / phys * 1e3:.3f} ms/physics step), kernels "
              f"{p['device_kernel_ms']:.1f} ms, {p['launches_per_physics_step']:.0f} launches/step", flush=True)
        for k, v in list(p["parts"].items())[:12]:
            print(f"   {k:<36} {v['ms']:9.1f} ms {100 * v['share']:5.1f} %", flush=True)
        with open(f"{out}/profile.json", "w") as f:
            json.dump(res, f, indent=1, default=float)
    with tarfile.open(f"{out}/profile_raw.tar.xz", "w:xz") as tar:
        for f in raw:
            tar.add(f, arcname=f.replace(path + "/", ""))
    if os.path.getsize(f"{out}/profile_raw.tar.xz") > 15 * 2**20:      # over what comes back from a device call
        os.replace(f"{out}/profile_raw.tar.xz", f"{path}/profile_raw.tar.xz")


if __name__ == "__main__":
    main()
