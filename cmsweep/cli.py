"""cmsweep: N logistic-map chaos elements driving a MuJoCo body, thousands of instances at once.

Each command below turns its flags into a configuration and makes one call; `python -m cmsweep
COMMAND --help` describes its flags. Bad input is one line on stderr and exit code 2, before
anything runs or is written.
"""

import argparse
import json
import pathlib
import sys

import numpy as np

from cmsweep.errors import InputError
from cmsweep.experiments.presets import PRESETS
from cmsweep.experiments.spec import add_flags
from cmsweep.model.body import available_models
from cmsweep.model.interface import GAIN_NAMES

EXAMPLES = """examples:
  python -m cmsweep grid --a 1.3:1.8 --eps 0:0.5          the Fig. 7 maps -> results/fig7/
  python -m cmsweep grid --spec sweeps/fig4.toml --ics 8  a paper experiment, 8 ICs per cell
  python -m cmsweep run --preset fig5 --out fig5.parquet  one instance: trace + plot
  python -m cmsweep reproduce --quick --out report/       the paper's claims as measured shares
"""
BACKEND_HELP = ("mjx: JAX/MJX, float32, batched on the default device; mujoco: MuJoCo C on all cores, "
                "float64, batched; reference: one instance at a time, MuJoCo C + NumPy float64")
DETERMINISTIC_HELP = ("XLA's deterministic GPU ops: a rerun gives the same bits (default: GPU reruns differ by "
                      "float32 rounding, which chaos grows); about 4x slower at the grid's batch on an H100")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse would print the whole usage)
        raise InputError(message)


def _experiment_flags(p, grid_syntax):
    """The flags of an experiment, shared by run and grid: grid takes grid syntax (lo:hi:step,
    lists), run single numbers."""
    value = str if grid_syntax else float
    how = "; grid syntax: lo:hi (step 0.05), lo:hi:step, a value or a comma list" if grid_syntax else ""
    p.add_argument("--preset", choices=sorted(PRESETS), help="start from a paper experiment (flags override it)")
    p.add_argument("--model", help="body: " + ", ".join(available_models()))
    p.add_argument("--rule", help="update rule A, B or C (eqs 4-6)")
    p.add_argument("--sensor", help="sensor the elements read (the body's: tension, length, angle)")
    p.add_argument("--a", type=value, help="logistic-map parameter a" + how)
    if grid_syntax:
        p.add_argument("--eps", help="eps1 = eps2, one axis" + how)
    p.add_argument("--eps1", type=value, help="GCM-like coupling eps1" + how)
    p.add_argument("--eps2", type=value, help="CML-like coupling eps2" + how)
    for name in GAIN_NAMES:
        p.add_argument("--" + name.replace("_", "-"), dest=name, type=value, help=f"interface {name} (eqs 7-10)" + how)
    p.add_argument("--steps", type=int, help="chaos steps (default 310)")
    p.add_argument("--tc", type=float, help="chaos period in s (default: the body's)")
    add_flags(p, grid_syntax)                  # --reading, --body.NAME (and grid's --map)


def _add_run(sub):
    p = sub.add_parser("run", help="one instance: its per-step trace (parquet) and a trajectory/cluster plot",
                       description="One instance of an experiment (default: the Fig. 4 preset).")
    _experiment_flags(p, grid_syntax=False)
    p.add_argument("--seed", type=int, default=0, help="initial u ~ U(0, 1) from this seed")
    p.add_argument("--backend", default="mjx", help=BACKEND_HELP + " (default mjx)")
    p.add_argument("--out", required=True, help="output parquet file; the plot goes beside it (.png)")
    p.add_argument("--no-plot", action="store_true")


def _add_grid(sub):
    p = sub.add_parser("grid", help="a sweep over (a, eps, gains) x ICs: parquet rows and the Fig. 7 maps",
                       description="A sweep: every cell of the grid times --ics initial conditions, in chunks "
                                   "written as they finish; the same command resumes an interrupted sweep.",
                       epilog="Writes OUT/instances.parquet (one row per instance), OUT/cells.parquet (one row "
                              "per cell), OUT/traces.parquet (each instance's trace), OUT/fig7.png, OUT/explore.html "
                              "(the interactive explorer) and OUT/run.json.")
    p.add_argument("--spec", help="sweep spec TOML (sweeps/NAME.toml); flags override it")
    _experiment_flags(p, grid_syntax=True)
    p.add_argument("--ics", type=int, help="initial conditions per cell (default 10)")
    p.add_argument("--seed", type=int, help="IC k of every cell uses seed + k (default 0)")
    p.add_argument("--no-tangent", dest="tangent", action="store_const", const=False,
                   help="skip the whole system's exponent (faster)")
    p.add_argument("--no-traces", dest="traces", action="store_false",
                   help="keep no traces.parquet (the explorer then shows maps and tables, no plots)")
    p.add_argument("--backend", default="auto", help=BACKEND_HELP + "; auto (default): mjx on a GPU, else mujoco")
    p.add_argument("--chunk", type=int, help="instances per chunk (default: 32768 per GPU, 256 on a CPU)")
    p.add_argument("--out", help="output directory (default results/NAME)")
    p.add_argument("--overwrite", action="store_true", help="replace a different sweep in --out")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)
    _ray_flags(p, "the chunks", "each chunk a task: one GPU for mjx on a cluster with GPUs, --ray-cpus cores "
                                "otherwise; failed tasks are retried, finished chunks kept")


def _ray_flags(p, what, how):
    p.add_argument("--ray", metavar="ADDRESS",
                   help=f"compute {what} on the Ray cluster at ADDRESS (HOST:PORT of its head, 'auto': the one "
                        f"`ray start` started here, 'local': start one on this machine), {how}; needs "
                        f"pip install -e \".[ray]\" and, on several machines, a shared filesystem for --out")
    p.add_argument("--ray-cpus", type=int, metavar="N",
                   help="cores per CPU task under --ray (the mujoco backend's threads; default 4, at most a node's)")


def _add_explore(sub):
    p = sub.add_parser("explore", help="(re)build a sweep's interactive explorer, DIR/explore.html",
                       description="One self-contained page from a sweep directory's parquet files: the maps, "
                                   "and for a clicked cell its instances, trajectories and cluster plots "
                                   "(docs/explorer.md). It opens from disk, offline.")
    p.add_argument("dir", help="a grid output directory (instances.parquet; cells.parquet and traces.parquet "
                               "where present)")
    p.add_argument("--out", help="output .html file (default DIR/explore.html)")


def _add_reproduce(sub):
    p = sub.add_parser("reproduce", help="the paper's claims as measured shares of ICs: DIR/report.md",
                       description="Each claim of sections 3.1-3.2 of the paper, judged over 32 initial "
                                   "conditions (8 with --quick); an interrupted run resumes.")
    p.add_argument("--quick", action="store_true", help="8 ICs per claim instead of 32")
    p.add_argument("--seeds", help="the ICs as LO:HI, HI excluded (default 0:32, 0:8 with --quick)")
    p.add_argument("--choices", help="free choices for every claim: a search's DIR/best.json")
    p.add_argument("--grid", help="a Fig. 7 grid's output directory: judge the map claims on its cells")
    p.add_argument("--claims", help="comma list of claim keys (default: all)")
    p.add_argument("--backend", default="reference", help=BACKEND_HELP + " (default reference)")
    p.add_argument("--overwrite", action="store_true",
                   help="recompute claims already saved in DIR (default: keep them)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)
    p.add_argument("--ray", metavar="ADDRESS",
                   help="run the claims on the Ray cluster at ADDRESS (as grid's --ray), one task each: "
                        "a GPU for mjx on a cluster with GPUs, else a core")


def _add_search(sub):
    p = sub.add_parser("search", help="the model's free choices searched jointly against the claims",
                       description="CatCMA over a space of free choices (body quantities, the sensor reading, "
                                   "a claim's rule or eps), a generation of candidates x claims x ICs at a time; "
                                   "resumable. Writes DIR/candidates.parquet, best.json, summary.md, tradeoffs.png.")
    p.add_argument("--space", required=True, help="space TOML (sweeps/search/NAME.toml)")
    p.add_argument("--claims", help="comma list of claim keys (default: the space's, else all muscle-joint claims)")
    p.add_argument("--budget", type=int, required=True, help="candidates to evaluate (whole generations)")
    p.add_argument("--seeds", default="1000:1008", help="the ICs judged, LO:HI (default 1000:1008, apart from "
                                                        "reproduce's 0:32)")
    p.add_argument("--population", type=int, help="candidates per generation (default: the space's, else 32)")
    p.add_argument("--seed", type=int, default=0, help="the optimiser's seed")
    p.add_argument("--backend", default="auto", help=BACKEND_HELP + " (default auto)")
    p.add_argument("--overwrite", action="store_true", help="start again in DIR")
    p.add_argument("--out", required=True, help="output directory")


def _add_render(sub):
    p = sub.add_parser("render", help="a GIF of one instance of a sweep spec, rendered offscreen",
                       description="Renders the first cell of a spec with MuJoCo's offscreen renderer "
                                   "(OSMesa; MUJOCO_GL=egl on a GPU).")
    p.add_argument("--spec", required=True, help="sweep spec (sweeps/NAME.toml); its first cell is shown")
    p.add_argument("--ic", type=int, default=0, help="initial condition index (seed = spec seed + ic)")
    p.add_argument("--steps", type=int, help="chaos steps (default: the spec's)")
    p.add_argument("--every", type=int, default=3, help="a frame every N physics steps")
    p.add_argument("--out", required=True, help="output .gif")


def _add_verify(sub):
    p = sub.add_parser("verify", help="MJX against the float64 reference on a set of presets; exit 1 on failure",
                       description="One chaos step from a shared state, the horizon of agreement of the "
                                   "closed loops, and ensemble statistics.")
    p.add_argument("--cases", default="fig3,fig4,fig5,fig6", help="comma list of presets")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--steps", type=int, default=310)


def _add_behaviour(sub):
    p = sub.add_parser("behaviour", help="section 3.1.2's claims as fractions over seeds",
                       description="Rhythm early and late, onset, clusters for the presets of Figs 3-6.")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--backend", default="reference", help=BACKEND_HELP + " (default reference)")
    p.add_argument("--measures", action="store_true",
                   help="also the class, the paper's Lyapunov verdict and the whole system's exponent (MJX)")


def _add_bench(sub):
    from cmsweep.reports.bench import WORKLOADS
    p = sub.add_parser("bench", help="throughput table on the default device",
                       description="Instance-steps per second of each backend and workload, side by side.")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", help="also write OUT.csv and OUT.json")
    p.add_argument("--steps", type=int, help="chaos steps per rollout (default 310; the insect 353)")
    p.add_argument("--sizes", help="comma list of rollout batch sizes (default by device)")
    p.add_argument("--skip", default="", help="comma list of workloads to leave out: " + ", ".join(WORKLOADS))
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)


def _add_lyap(sub):
    p = sub.add_parser("lyap", help="Lyapunov spectrum of a time series (TISEAN lyap_spec's method)")
    p.add_argument("file", help="one-column text file, or a parquet file with --column")
    p.add_argument("-m", type=int, default=2, help="embedding dimension (default 2)")
    p.add_argument("-k", type=int, default=30, help="number of nearest neighbours (default 30)")
    p.add_argument("--column", help="parquet column name (e.g. x), or a text file's column number (1 = first)")
    p.add_argument("--backend", choices=("numpy", "jax"), default="numpy",
                   help="numpy: float64 reference; jax: the batched float32 estimator")


def _add_classify(sub):
    p = sub.add_parser("classify", help="Table 2 class, onset, period and switches of any (x, y) trace file",
                       description="Judges a trace by the rule of the sweeps (docs/measurements.md): a `run` "
                                   "parquet, a CSV with a header, or a text file of numbers.")
    p.add_argument("file", help="trace file: .parquet, .csv or text")
    p.add_argument("--columns", default="x,y", help="the two columns of the global variable: names, or numbers "
                                                    "for a text file (default x,y)")
    p.add_argument("--tc", type=float, help="chaos period in s (default: the file's metadata, else 0.21)")
    p.add_argument("--json", action="store_true", help="print one JSON object (class, still, onset_s, "
                                                       "period_steps, switches, patterns, ...)")


def _add_itinerancy(sub):
    p = sub.add_parser("itinerancy", help="the rhythmic patterns of a spec's runs and the switches between them",
                       description="Per cell of a spec: pattern types across initial conditions (nodes), "
                                   "switches from one to the next (edges) and dwell times; writes "
                                   "DIR/patterns.csv, DIR/switches.csv and DIR/switch_graph.png.")
    p.add_argument("--spec", required=True, help="sweep spec (sweeps/NAME.toml)")
    p.add_argument("--ics", type=int, help="initial conditions per cell (default: the spec's)")
    p.add_argument("--steps", type=int, help="chaos steps (default: the spec's)")
    p.add_argument("--backend", default="mujoco", help=BACKEND_HELP + " (default mujoco)")
    p.add_argument("--out", required=True, help="output directory")


def _add_coupled_map(sub, kind, eq):
    p = sub.add_parser(kind, help=f"the pure {kind.upper()} {eq}: cluster count and phase")
    p.add_argument("--a", type=float, required=True)
    p.add_argument("--eps", type=float, required=True)
    p.add_argument("--n", type=int, default=12, help="number of elements")
    p.add_argument("--seed", type=int, default=0, help="first seed; --ics seeds from here")
    p.add_argument("--ics", type=int, default=1, help="initial conditions (the phase needs several)")
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--tol", type=float, default=1e-3, help="cluster tolerance on |x_i - x_j|")


def parser():
    p = _Parser(prog="python -m cmsweep", description=__doc__.split("\n\n")[0], epilog=EXAMPLES,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    for add in (_add_run, _add_grid, _add_explore, _add_reproduce, _add_search, _add_render, _add_verify, _add_behaviour,
                _add_bench, _add_lyap, _add_classify, _add_itinerancy):
        add(sub)
    _add_coupled_map(sub, "gcm", "eq. (2)")
    _add_coupled_map(sub, "cml", "eq. (1)")
    return p


def _experiment_options(args, keys):
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def _cmd_run(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.experiments.spec import SPEC_KEYS, sweep_from
    from cmsweep.pipeline.instance import run_instance

    backend = resolve_backend(args.backend)
    sweep = sweep_from(None, _experiment_options(args, SPEC_KEYS), default_preset="fig4")
    trace, paths = run_instance(sweep, backend, args.out, plot=not args.no_plot)
    print(f"wrote {' and '.join(map(str, paths))} ({sweep.setup.n_steps} steps, backend {backend}"
          f"{', DIVERGED' if trace.diverged else ''})")
    return 0


def _cmd_grid(args):
    from cmsweep.api import make_sweep, sweep_dir
    from cmsweep.experiments.spec import SPEC_KEYS
    from cmsweep.pipeline.ray_tasks import TaskFailed
    from cmsweep.pipeline.sweep import run_sweep

    if args.ray_cpus is not None and args.ray is None:
        raise InputError("--ray-cpus goes with --ray")
    sweep = make_sweep(args.spec, **_experiment_options(args, SPEC_KEYS))
    out = sweep_dir(args.out, sweep)
    try:
        _, cells, summary = run_sweep(sweep, out, args.backend, args.chunk, args.overwrite, args.quiet,
                                      traces=args.traces, ray=args.ray, ray_cpus=args.ray_cpus)
    except TaskFailed as err:
        print(f"cmsweep: error: {err}; finished chunks are kept, the same command resumes", file=sys.stderr)
        return 1
    print(f"wrote {out}/instances.parquet ({summary['instances']} instances), cells.parquet "
          f"({len(cells)} cells), {'traces.parquet, ' if args.traces else ''}fig7.png, explore.html; "
          f"{summary['wall_s']:.1f} s (compile {summary['compile_s']:.1f}, "
          f"simulate {summary['simulate_s']:.1f}, analyse {summary['analyse_s']:.1f}); rank correlation of "
          f"p_ordered with the class per cell: {summary['rank_corr_p_ordered_vs_class']:.2f}")
    return 0


def _cmd_explore(args):
    import pathlib

    from cmsweep.pipeline.output import check_writable
    from cmsweep.reports.explorer import write_explorer

    directory = pathlib.Path(args.dir)
    if not directory.is_dir():
        raise InputError(f"{directory} is not a directory (give a grid's output directory)")
    out = check_writable(args.out) if args.out else None
    path, info = write_explorer(directory, path=out)
    print(f"wrote {path} ({info['cells']} cells, {info['instances']} instances, "
          f"{'traces of ' + str(info['traced']) if info['traced'] else 'no traces'}; "
          f"{path.stat().st_size / 1e6:.1f} MB)")
    return 0


def _claim_keys(text):
    from cmsweep.experiments.claims import CLAIMS
    claims = [c.strip() for c in text.split(",") if c.strip()] if text else None
    unknown = sorted(set(claims or ()) - {c.key for c in CLAIMS})
    if unknown:
        raise InputError(f"unknown claim(s) {', '.join(unknown)}; expected {', '.join(c.key for c in CLAIMS)}")
    return claims


def _cmd_search(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.experiments.claims import CLAIMS, MUSCLE_CLAIMS
    from cmsweep.experiments.search import load_space, run_search
    from cmsweep.model.body_fields import template
    from cmsweep.reports.reproduce import parse_seeds
    from cmsweep.reports.search import write_summary

    space = load_space(args.space, lambda name: template(name) is not None)
    keys = _claim_keys(args.claims) or list(space.claims) or list(MUSCLE_CLAIMS)
    if args.budget < 1 or (args.population is not None and args.population < 2):
        raise InputError("need --budget >= 1 and --population >= 2")
    backend = resolve_backend(args.backend)
    claims = [c for c in CLAIMS if c.key in keys]
    table = run_search(space, claims, list(parse_seeds(args.seeds)), args.budget, args.out, backend,
                       args.population, args.seed, args.overwrite)
    config = json.loads((pathlib.Path(args.out) / "search.json").read_text())
    best = write_summary(args.out, space, table, config)
    print(f"wrote {args.out}/candidates.parquet ({len(table)} candidates), summary.md, tradeoffs.png, best.json: "
          f"best score {table['score'].max():.2f} of {len(claims)}; {best}")
    return 0


def _cmd_reproduce(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.reports.reproduce import parse_seeds, run_reproduce, verdict
    from cmsweep.reports.search import load_choices

    claims = _claim_keys(args.claims)
    backend = resolve_backend(args.backend)
    seeds = parse_seeds(args.seeds) if args.seeds else None
    choices = load_choices(args.choices) if args.choices else None
    from cmsweep.pipeline.ray_tasks import TaskFailed
    try:
        results = run_reproduce(args.out, args.quick, backend, claims, args.overwrite, ray=args.ray, seeds=seeds,
                                choices=choices, grid=args.grid)
    except TaskFailed as err:
        print(f"cmsweep: error: {err}; finished claims are kept, the same command resumes", file=sys.stderr)
        return 1
    for claim, share, measured, _ in results:
        print(f"{claim.key:<10} {verdict(share):<15} {measured}")
    print(f"wrote {args.out}/report.md")
    return 0


def _cmd_render(args):
    from cmsweep.experiments.spec import sweep_from
    from cmsweep.model.body import load_body
    from cmsweep.pipeline.output import check_writable
    from cmsweep.reports.render import render_run

    if not args.out.endswith(".gif"):
        raise InputError("--out must end in .gif")
    out = check_writable(args.out)
    if args.ic < 0 or args.every < 1:
        raise InputError("--ic must be >= 0 and --every >= 1")
    sweep = sweep_from(args.spec, {"steps": args.steps})
    body = load_body(sweep.setup.model, sweep.setup.tc)
    cls, n = render_run(body, sweep.setup, sweep.instance(0, args.ic, body.n_elements), out, every=args.every)
    print(f"wrote {out} ({n} frames, class {cls})")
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
    from cmsweep.engine import resolve_backend
    from cmsweep.reports.behaviour import measures_table, table

    if args.seeds < 1:
        raise InputError("--seeds must be at least 1")
    print(table(range(args.seeds), resolve_backend(args.backend)))
    if args.measures:
        print()
        print(measures_table(range(args.seeds)))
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


def _cmd_lyap(args):
    from cmsweep.measures.lyapunov import SeriesError, lyap_spec_batch, lyap_spec_np
    from cmsweep.pipeline.series_file import read_series

    x = read_series(args.file, args.column)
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


def _cmd_classify(args):
    from cmsweep.measures.table import judge
    from cmsweep.pipeline.series_file import read_xy
    from cmsweep.reports.classify import as_json, as_text

    xy, tc = read_xy(args.file, args.columns)
    tc = args.tc or tc or 0.21
    if tc <= 0:
        raise InputError(f"--tc {tc}: must be positive")
    if not np.isfinite(xy).all():
        raise InputError(f"{args.file}: the trace has non-finite values (a diverged run?)")
    result = judge(xy, tc)
    print(as_json(result) if args.json else as_text(result))
    return 0


def _cmd_itinerancy(args):
    from cmsweep.api import make_sweep
    from cmsweep.engine import resolve_backend
    from cmsweep.reports.itinerancy import run_itinerancy

    backend = resolve_backend(args.backend)
    sweep = make_sweep(args.spec, ics=args.ics, steps=args.steps, tangent=False)
    nodes, edges = run_itinerancy(sweep, backend, args.out)
    print(f"wrote {args.out}/patterns.csv ({len(nodes)} pattern types over {nodes['cell'].nunique() if len(nodes) else 0} "
          f"cells with rhythm), switches.csv ({int(edges['count'].sum()) if len(edges) else 0} switches), switch_graph.png")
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


COMMANDS = {"run": _cmd_run, "grid": _cmd_grid, "explore": _cmd_explore, "reproduce": _cmd_reproduce, "search": _cmd_search,
            "render": _cmd_render, "verify": _cmd_verify, "behaviour": _cmd_behaviour, "bench": _cmd_bench, "lyap": _cmd_lyap,
            "classify": _cmd_classify, "itinerancy": _cmd_itinerancy, "gcm": _cmd_coupled_map, "cml": _cmd_coupled_map}


def main(argv=None):
    try:
        args = parser().parse_args(argv)
        if getattr(args, "deterministic", False):   # before any command starts a device
            from cmsweep.engine.determinism import request
            request()
        return COMMANDS[args.command](args)
    except InputError as e:
        print(f"cmsweep: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ncmsweep: interrupted; finished chunks are kept, the same command resumes", file=sys.stderr)
        return 130
    except OSError as e:   # e.g. an output directory that cannot be created
        print(f"cmsweep: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
