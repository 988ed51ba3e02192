"""Command line: `python -m cmsweep COMMAND`. One `_add_COMMAND` per subcommand builds its
arguments, one `_cmd_COMMAND` checks them and runs it, and `main` dispatches through COMMANDS.

Errors in the input are reported as one line on stderr with exit code 2, before anything runs
or is written.
"""

import argparse
import pathlib
import sys

from cmsweep.model.body import BodyError, available_models, load_body
from cmsweep.model.params import InputError, Setup, check, gains_with
from cmsweep.experiments.presets import PRESETS, default_gains


DETERMINISTIC_HELP = ("XLA's deterministic GPU ops: a rerun gives the same bits (default: GPU reruns differ by "
                      "float32 rounding, which chaos grows); 4.2x slower at the grid's batch on an H100")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse would print the whole usage)
        raise InputError(message)


def _add_run(sub):
    p = sub.add_parser("run", help="one instance, per-step trace to parquet and a trajectory/cluster plot")
    p.add_argument("--preset", choices=sorted(PRESETS), help="start from a paper experiment (flags override it)")
    p.add_argument("--model", help="body: " + ", ".join(available_models()))
    p.add_argument("--rule", help="update rule A, B or C")
    p.add_argument("--sensor", help="sensor kind the elements read (tension, length)")
    p.add_argument("--a", type=float)
    p.add_argument("--eps1", type=float)
    p.add_argument("--eps2", type=float)
    p.add_argument("--seed", type=int, default=0, help="initial u ~ U(0, 1) from this seed")
    p.add_argument("--steps", type=int, default=310, help="chaos steps")
    p.add_argument("--tc", type=float, help="chaos period in s (default: the body's)")
    p.add_argument("--backend", choices=("mjx", "cpu"), default="mjx",
                   help="mjx: the batched JAX engine (float32); cpu: exact path, MuJoCo C + NumPy float64")
    for name in ("g_u", "o_u", "g_uout", "o_uout", "g_sin", "o_sin", "g_s", "o_s"):
        p.add_argument("--" + name.replace("_", "-"), dest=name, type=float, help=f"interface {name}")
    p.add_argument("--out", required=True, help="output parquet file; the plot goes beside it (.png)")
    p.add_argument("--no-plot", action="store_true")


def _add_verify(sub):
    p = sub.add_parser("verify", help="MJX vs CPU MuJoCo agreement on a set of instances; exit 1 on failure")
    p.add_argument("--cases", default="fig3,fig4,fig5,fig6", help="comma list of presets")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--steps", type=int, default=310)


def _add_behaviour(sub):
    p = sub.add_parser("behaviour", help="section 3.1.2 claims as fractions over seeds")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--backend", choices=("mjx", "cpu"), default="cpu")
    p.add_argument("--measures", action="store_true",
                   help="also the class, the paper's Lyapunov verdict and the tangent exponent (MJX)")


def _add_lyap(sub):
    p = sub.add_parser("lyap", help="Lyapunov spectrum of a time series (TISEAN lyap_spec method)")
    p.add_argument("file", help="one-column text file, or a parquet file with --column")
    p.add_argument("-m", type=int, default=2, help="embedding dimension (default 2)")
    p.add_argument("-k", type=int, default=30, help="number of nearest neighbours (default 30)")
    p.add_argument("--column", help="parquet column name (e.g. x), or a text file's column number (1 = first)")
    p.add_argument("--backend", choices=("numpy", "jax"), default="numpy",
                   help="numpy: float64 reference; jax: the batched float32 estimator")


def _add_coupled_map(sub, kind, eq):
    p = sub.add_parser(kind, help=f"the pure {kind.upper()} {eq}: cluster count and phase")
    p.add_argument("--a", type=float, required=True)
    p.add_argument("--eps", type=float, required=True)
    p.add_argument("--n", type=int, default=12, help="number of elements")
    p.add_argument("--seed", type=int, default=0, help="first seed; --ics seeds from here")
    p.add_argument("--ics", type=int, default=1, help="initial conditions (the phase needs several)")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--tol", type=float, default=1e-3, help="cluster tolerance on |x_i - x_j|")


def _add_grid(sub):
    p = sub.add_parser("grid", help="a sweep over (a, eps, ...) x ICs: parquet rows and the Fig. 7 maps")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)
    p.add_argument("--spec", help="sweep spec TOML (sweeps/NAME.toml); flags override it")
    p.add_argument("--preset", choices=sorted(PRESETS), help="paper experiment to start from (default fig7)")
    p.add_argument("--a", help="lo:hi (step 0.05), lo:hi:step, value or comma list")
    p.add_argument("--eps", help="sets eps1 = eps2 (one axis); grid syntax")
    p.add_argument("--eps1")
    p.add_argument("--eps2")
    for name in ("g_u", "o_u", "g_uout", "o_uout", "g_sin", "o_sin", "g_s", "o_s"):
        p.add_argument("--" + name.replace("_", "-"), dest=name, help=f"interface {name}; grid syntax")
    p.add_argument("--ics", type=int, help="initial conditions per cell (default 10)")
    p.add_argument("--seed", type=int, help="IC k of every cell uses seed + k (default 0)")
    p.add_argument("--rule")
    p.add_argument("--sensor")
    p.add_argument("--model")
    p.add_argument("--steps", type=int)
    p.add_argument("--tc", type=float)
    p.add_argument("--no-tangent", dest="tangent", action="store_const", const=False,
                   help="skip the tangent-space exponent (faster)")
    p.add_argument("--backend", choices=("auto", "mjx", "cpu"), default="auto",
                   help="mjx: batched JAX engine; cpu: CPU MuJoCo on all cores (mujoco.rollout), float64; auto: mjx on a GPU")
    p.add_argument("--chunk", type=int, help="instances per compiled call (default: 32768 per GPU, 256 on a CPU)")
    p.add_argument("--out", help="output directory (default results/NAME)")
    p.add_argument("--overwrite", action="store_true", help="replace a different sweep in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--distributed", action="store_true",
                   help="jax.distributed.initialize() from the cluster environment (SLURM, ...); "
                        "every process runs the same command and takes its share of the chunks")
    p.add_argument("--coordinator", help="HOST:PORT of process 0, for jax.distributed without a cluster manager")
    p.add_argument("--num-processes", type=int)
    p.add_argument("--process-id", type=int)


def _add_bench(sub):
    p = sub.add_parser("bench", help="throughput table on the default device")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", help="also write OUT.csv and OUT.json")
    p.add_argument("--steps", type=int, help="chaos steps per rollout (default 310; the insect 353)")
    p.add_argument("--sizes", help="comma list of rollout batch sizes (default by device)")
    from cmsweep.reports.bench import WORKLOADS
    p.add_argument("--skip", default="", help="comma list of workloads to leave out: " + ", ".join(WORKLOADS))


def _add_reproduce(sub):
    p = sub.add_parser("reproduce", help="the paper's claims as measured fractions: DIR/report.md")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)
    p.add_argument("--quick", action="store_true", help="8 ICs per claim instead of 32")
    p.add_argument("--claims", help="comma list of claim keys (default: all)")
    p.add_argument("--backend", choices=("mjx", "cpu"), default="cpu")
    p.add_argument("--overwrite", action="store_true",
                   help="recompute claims already saved in DIR (default: keep them; an interrupted run resumes)")
    p.add_argument("--out", required=True, help="output directory")


def _add_render(sub):
    p = sub.add_parser("render", help="a GIF of one instance of a sweep spec, rendered offscreen")
    p.add_argument("--spec", required=True, help="sweep spec (sweeps/NAME.toml); its first cell is shown")
    p.add_argument("--ic", type=int, default=0, help="initial condition index (seed = spec seed + ic)")
    p.add_argument("--steps", type=int, help="chaos steps (default: the spec's)")
    p.add_argument("--every", type=int, default=3, help="a frame every N physics steps")
    p.add_argument("--out", required=True, help="output .gif")


def parser():
    p = _Parser(prog="python -m cmsweep", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_run(sub)
    _add_verify(sub)
    _add_behaviour(sub)
    _add_grid(sub)
    _add_reproduce(sub)
    _add_render(sub)
    _add_bench(sub)
    _add_lyap(sub)
    _add_coupled_map(sub, "gcm", "eq. (2)")
    _add_coupled_map(sub, "cml", "eq. (1)")
    return p


def _read_series(path, column):
    import numpy as np

    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file")
    if path.suffix == ".parquet":
        import pandas as pd
        df = pd.read_parquet(path)
        if column is None or column not in df.columns:
            raise InputError(f"give --column, one of {', '.join(map(str, df.columns))}")
        return df[column].to_numpy(dtype=float)
    try:
        x = np.loadtxt(path, ndmin=2, comments="#")
    except ValueError as e:
        raise InputError(f"cannot read {path} as numbers: {str(e).splitlines()[0]}")
    if column is not None and not str(column).isdigit():
        raise InputError(f"--column for a text file is a column number (1 = first), not {column!r}")
    col = 0 if column is None else int(column) - 1
    if x.size == 0 or not 0 <= col < x.shape[1]:
        raise InputError(f"{path} has no column {col + 1}")
    return x[:, col]


def _cmd_grid(args):
    from cmsweep.experiments.spec import SPEC_KEYS, load_spec, resolve

    spec = load_spec(args.spec) if args.spec else {}
    flags = {k: getattr(args, k, None) for k in SPEC_KEYS if hasattr(args, k)}
    if args.preset:
        flags["preset"] = args.preset
    sweep = resolve(spec, flags)
    if sweep.setup.model not in available_models():
        raise InputError(f"unknown model {sweep.setup.model!r}; available: {', '.join(available_models())}")
    out = pathlib.Path(args.out or pathlib.Path("results") / sweep.name)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file, not a directory")
    parent = out.parent if str(out.parent) else pathlib.Path(".")
    if not out.exists() and not parent.exists() and parent != pathlib.Path("results"):
        raise InputError(f"cannot create {out}: {parent} does not exist")
    _init_distributed(args)
    from cmsweep.pipeline.sweep import run_sweep
    _, cells, summary = run_sweep(sweep, out, args.backend, args.chunk, args.overwrite, args.quiet)
    if cells is None:
        print(f"process {summary['process']}: computed its {summary['instances']} instances in "
              f"{summary['wall_s']:.1f} s; process 0 merges into {out}")
        return 0
    print(f"wrote {out}/instances.parquet ({summary['instances']} instances), cells.parquet "
          f"({len(cells)} cells), fig7.png; {summary['wall_s']:.1f} s (compile {summary['compile_s']:.1f}, "
          f"simulate {summary['simulate_s']:.1f}, analyse {summary['analyse_s']:.1f}); rank correlation of "
          f"p_ordered with the class per cell: {summary['rank_corr_p_ordered_vs_class']:.2f}")
    return 0


def _init_distributed(args):
    explicit = (args.coordinator, args.num_processes, args.process_id)
    if not args.distributed and all(v is None for v in explicit):
        return
    if not args.distributed and any(v is None for v in explicit):
        raise InputError("--coordinator, --num-processes and --process-id go together")
    if args.num_processes is not None and not 0 <= args.process_id < args.num_processes:
        raise InputError("--process-id must be in [0, --num-processes)")
    import jax
    try:
        if args.distributed and all(v is None for v in explicit):
            jax.distributed.initialize()
        else:
            jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    except (RuntimeError, ValueError) as err:
        raise InputError(f"jax.distributed could not start: {str(err).splitlines()[0]}") from None


def _cmd_render(args):
    from cmsweep.experiments.spec import load_spec, resolve
    from cmsweep.model.params import Params, initial_u

    if not args.out.endswith(".gif"):
        raise InputError("--out must end in .gif")
    out = pathlib.Path(args.out)
    from cmsweep.pipeline.output import check_writable
    check_writable(out)
    if args.ic < 0 or args.every < 1:
        raise InputError("--ic must be >= 0 and --every >= 1")
    flags = {"steps": args.steps} if args.steps else {}
    sweep = resolve(load_spec(args.spec), flags)
    body = load_body(sweep.setup.model, sweep.setup.tc)
    cell = sweep.cells()[0]
    from cmsweep.model.interface import Gains
    gains = Gains(**{k: cell[k] for k in ("g_u", "o_u", "g_uout", "o_uout", "g_sin", "o_sin", "g_s", "o_s")})
    params = Params(cell["a"], cell["eps1"], cell["eps2"], gains, initial_u(sweep.seed + args.ic, body.n_elements))
    from cmsweep.reports.render import render_run
    cls, n = render_run(body, sweep.setup, params, out, every=args.every)
    print(f"wrote {out} ({n} frames, class {cls})")
    return 0


def _cmd_lyap(args):
    from cmsweep.measures.lyapunov import SeriesError, lyap_spec_batch, lyap_spec_np

    x = _read_series(args.file, args.column)
    try:
        if args.backend == "numpy":
            lam, singular = lyap_spec_np(x, args.m, args.k)
        else:
            lam, singular = (v[0] for v in lyap_spec_batch(x[None, :], args.m, args.k))
    except SeriesError as e:
        raise InputError(str(e))
    if singular:
        print("cmsweep: singular local fit (exactly repeating data?); no exponents", file=sys.stderr)
        return 1
    print(f"{len(x) - args.m} " + " ".join(f"{v:e}" for v in lam))
    return 0


def _cmd_coupled_map(args):
    from cmsweep.measures.clusters import count_clusters, iterate, phase

    if not 0.0 < args.a <= 2.0:
        raise InputError(f"a = {args.a} is outside (0, 2]")
    if not 0.0 <= args.eps <= 1.0:
        raise InputError(f"eps = {args.eps} is outside [0, 1]")
    if args.n < 3 or args.ics < 1 or args.steps < 50:
        raise InputError("need --n >= 3, --ics >= 1, --steps >= 50")
    counts = [count_clusters(iterate(args.command, args.a, args.eps, args.n, args.seed + i, args.steps),
                             tol=args.tol) for i in range(args.ics)]
    print(f"{args.command.upper()} a={args.a} eps={args.eps} N={args.n}: clusters per IC "
          f"{' '.join(map(str, counts))}; phase: {phase(counts, args.n)}")
    return 0


def _validate_early(args):
    if args.rule is not None and args.rule not in ("A", "B", "C"):
        raise InputError(f"unknown rule {args.rule!r}; expected one of A, B, C")
    if args.model is not None and args.model not in available_models():
        raise InputError(f"unknown model {args.model!r}; available: {', '.join(available_models())}")


def _cmd_run(args):
    from cmsweep.pipeline.output import check_writable, trace_frame, write_parquet
    from cmsweep.engine.single import describe, run_single

    _validate_early(args)
    base = PRESETS[args.preset] if args.preset else PRESETS["fig4"]
    model = args.model or base.model
    if model not in available_models():
        raise InputError(f"unknown model {model!r}; available: {', '.join(available_models())}")
    rule, sensor = args.rule or base.rule, args.sensor or base.sensor
    a = base.a if args.a is None else args.a
    eps1 = base.eps1 if args.eps1 is None else args.eps1
    eps2 = base.eps2 if args.eps2 is None else args.eps2
    setup = Setup(model, rule, sensor, args.steps, args.tc)
    check(setup, a, eps1, eps2)
    gains = base.gains if args.preset or (args.sensor in (None, base.sensor)) else default_gains(model, sensor)
    gains = gains_with(gains, **{k: getattr(args, k) for k in ("g_u", "o_u", "g_uout", "o_uout", "g_sin", "o_sin", "g_s", "o_s")})
    body = load_body(model, args.tc)
    if sensor not in body.sensors:
        raise InputError(f"model {model} has no sensor {sensor!r}; it has {', '.join(body.sensors)}")
    out = check_writable(args.out)
    png = out.with_suffix(".png")
    if not args.no_plot:
        check_writable(png)

    body, params, trace = run_single(setup, a, eps1, eps2, gains, args.seed, args.backend, body)
    meta = describe(setup, params, args.backend, args.seed) | {"tc": body.tc, "diverged": bool(trace.diverged)}
    write_parquet(trace_frame(trace, body.tc), out, meta)
    msg = f"wrote {out} ({setup.n_steps} steps, backend {args.backend}{', DIVERGED' if trace.diverged else ''})"
    if not args.no_plot:
        from cmsweep.reports.plots import trajectory_and_clusters
        title = (f"{model}, Type-{rule}, {sensor}, a={a}, eps1={eps1}, eps2={eps2}, seed={args.seed}, "
                 f"{args.backend}")
        trajectory_and_clusters(trace.xy, trace.u_out, title, png)
        msg += f" and {png}"
    print(msg)
    return 0


def _cmd_verify(args):
    from cmsweep.reports.verify import all_ok, format_table, verify

    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in cases if c not in PRESETS]
    if unknown:
        raise InputError(f"unknown case(s) {unknown}; presets: {', '.join(sorted(PRESETS))}")
    if args.seeds < 1 or args.steps < 1:
        raise InputError("--seeds and --steps must be at least 1")
    results = verify(cases, tuple(range(args.seeds)), args.steps)
    print(format_table(results))
    ok = all_ok(results)
    print("agreement: " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


def _cmd_behaviour(args):
    if args.seeds < 1:
        raise InputError("--seeds must be at least 1")
    from cmsweep.reports.behaviour import measures_table, table
    print(table(range(args.seeds), args.backend))
    if args.measures:
        print()
        print(measures_table(range(args.seeds)))
    return 0


def _cmd_reproduce(args):
    from cmsweep.reports.reproduce import CLAIMS, run_reproduce, verdict
    claims = None
    if args.claims:
        claims = [c.strip() for c in args.claims.split(",") if c.strip()]
        unknown = sorted(set(claims) - {c.key for c in CLAIMS})
        if unknown:
            raise InputError(f"unknown claim(s) {', '.join(unknown)}; expected {', '.join(c.key for c in CLAIMS)}")
    for claim, share, measured, _ in run_reproduce(args.out, args.quick, args.backend, claims, args.overwrite):
        print(f"{claim.key:<10} {verdict(share):<15} {measured}")
    print(f"wrote {args.out}/report.md")
    return 0


def _cmd_bench(args):
    from cmsweep.reports.bench import run_bench
    try:
        sizes = [int(v) for v in args.sizes.split(",")] if args.sizes else None
    except ValueError:
        raise InputError(f"--sizes {args.sizes!r}: expected a comma list of integers") from None
    if args.steps is not None and args.steps < 1 or sizes and min(sizes) < 1:
        raise InputError("--steps and --sizes must be positive")
    print(run_bench(args.quick, args.out, args.steps, sizes, [w for w in args.skip.split(",") if w]))
    return 0


COMMANDS = {"run": _cmd_run, "verify": _cmd_verify, "behaviour": _cmd_behaviour, "grid": _cmd_grid,
            "reproduce": _cmd_reproduce, "render": _cmd_render, "bench": _cmd_bench, "lyap": _cmd_lyap,
            "gcm": _cmd_coupled_map, "cml": _cmd_coupled_map}


def main(argv=None):
    try:
        args = parser().parse_args(argv)
        if getattr(args, "deterministic", False):   # before any command starts a device
            from cmsweep.engine.determinism import request
            request()
        return COMMANDS[args.command](args)
    except (InputError, BodyError) as e:
        print(f"cmsweep: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ncmsweep: interrupted; finished chunks are kept, the same command resumes", file=sys.stderr)
        return 130
    except OSError as e:   # e.g. an output directory that cannot be created
        print(f"cmsweep: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
