"""What each command does: its arguments turned into a configuration, checked, and one call."""

import json
import pathlib
import sys

import numpy as np

from cmsweep.errors import InputError
from cmsweep.config.presets import PRESETS

def _experiment_options(args, keys):
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def _cmd_run(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.config.spec import SPEC_KEYS, sweep_from
    from cmsweep.pipeline.instance import run_instance
    from cmsweep.pipeline.output import check_writable

    backend = resolve_backend(args.backend)
    sweep = sweep_from(None, _experiment_options(args, SPEC_KEYS), default_preset="fig4")
    paths = [check_writable(args.out)]
    if not args.no_plot:                 # the plot beside the parquet, its path checked before the run
        paths.append(check_writable(pathlib.Path(args.out).with_suffix(".png")))
    trace, params = run_instance(sweep, backend, args.out)
    if not args.no_plot:
        from cmsweep.reports.plots import instance_figure
        instance_figure(sweep.setup, params, sweep.seed, backend, trace, paths[1])
    print(f"wrote {' and '.join(map(str, paths))} ({sweep.setup.n_steps} steps, backend {backend}"
          f"{', DIVERGED' if trace.diverged else ''})")
    return 0


def _cmd_grid(args):
    from cmsweep.api import make_sweep, sweep_dir
    from cmsweep.config.spec import SPEC_KEYS
    from cmsweep.pipeline.ray_tasks import TaskFailed
    from cmsweep.pipeline.sweep import run_sweep

    if args.ray_cpus is not None and args.ray is None:
        raise InputError("--ray-cpus goes with --ray")
    sweep = make_sweep(args.spec, **_experiment_options(args, SPEC_KEYS))
    out = sweep_dir(args.out, sweep)
    try:
        instances, cells, summary = run_sweep(sweep, out, args.backend, args.chunk, args.overwrite, args.quiet,
                                              traces=args.traces, ray=args.ray, ray_cpus=args.ray_cpus)
    except TaskFailed as err:
        print(f"cmsweep: error: {err}; finished chunks are kept, the same command resumes", file=sys.stderr)
        return 1
    from cmsweep.reports.sweep_figures import draw_sweep
    draw_sweep(out, sweep, instances, cells, explore=args.explore)
    print(f"wrote {out}/instances.parquet ({summary['instances']} instances), cells.parquet "
          f"({len(cells)} cells), {'traces.parquet, ' if args.traces else ''}fig7.png{', explore.html' if args.explore else ''}; "
          f"{summary['wall_s']:.1f} s (compile {summary['compile_s']:.1f}, "
          f"simulate {summary['simulate_s']:.1f}, analyse {summary['analyse_s']:.1f})")
    print(_cells_in_words(cells, summary))
    return 0


def _cells_in_words(cells, summary):
    """What the maps say, for a reader: how much is ordered by each measure, the classes, and how
    far the paper's two maps agree."""
    from cmsweep.measures.order import DELTA
    shares = cells["majority_class"].value_counts(normalize=True)
    classes = ", ".join(f"{c} {shares.get(c, 0.0):.0%}" for c in "ABC")
    text = (f"ordered by the paper's measure (lambda_max <= {DELTA:g}): {cells['p_ordered'].mean():.0%} of runs; "
            f"majority class of the {len(cells)} cells: {classes}")
    if cells["p_true_ordered"].notna().any():
        text += f"; ordered by the whole system's exponent: {cells['p_true_ordered'].mean():.0%} of runs"
    rho = summary["rank_corr_p_ordered_vs_class"]
    if rho == rho:             # NaN with fewer than 3 cells
        agree = "agree" if rho >= 0.5 else "partly agree" if rho >= 0.2 else "do not agree"
        text += (f". The two maps {agree} (Spearman rank correlation of P(lambda_max <= delta) with the class, "
                 f"over cells: {rho:+.2f}; 1 alike, 0 unrelated, -1 opposite)")
    return text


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
    from cmsweep.experiments.search import run_search
    from cmsweep.experiments.space import load_space
    from cmsweep.model.body_fields import template
    from cmsweep.reports.search import write_summary

    space = load_space(args.space, lambda name: template(name) is not None)
    keys = _claim_keys(args.claims) or list(space.claims) or list(MUSCLE_CLAIMS)
    if args.budget < 1 or (args.population is not None and args.population < 2):
        raise InputError("need --budget >= 1 and --population >= 2")
    backend = resolve_backend(args.backend)
    claims = [c for c in CLAIMS if c.key in keys]
    # summary.md, best.json and tradeoffs.png after every generation: a long search can be read as it runs
    table = run_search(space, claims, list(args.seeds), args.budget, args.out, backend,
                       args.population, args.seed, args.overwrite,
                       after=lambda table, config: write_summary(args.out, space, table, config))
    config = json.loads((pathlib.Path(args.out) / "search.json").read_text())
    best = write_summary(args.out, space, table, config)
    print(f"wrote {args.out}/candidates.parquet ({len(table)} candidates), summary.md, tradeoffs.png, best.json: "
          f"best score {table['score'].max():.2f} of {len(claims)}; {json.dumps(best)}")
    return 0


def _cmd_reproduce(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.reports.reproduce import run_reproduce, verdict
    from cmsweep.reports.search import load_choices

    claims = _claim_keys(args.claims)
    backend = resolve_backend(args.backend)
    seeds = args.seeds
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
    from cmsweep.config.spec import sweep_from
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
    if args.steps < 1:
        raise InputError("--steps must be at least 1")
    results = verify(cases, tuple(args.seeds), args.steps, args.backend)
    print(format_table(results))
    ok = all_ok(results)
    print("agreement: " + ("PASS" if ok else "FAIL"))
    return 0 if ok else 1


def _cmd_behaviour(args):
    from cmsweep.engine import resolve_backend
    from cmsweep.reports.behaviour import measures_table, table

    print(table(args.seeds, resolve_backend(args.backend)))
    if args.measures:
        print()
        print(measures_table(args.seeds))
    return 0


def _cmd_bench(args):
    from cmsweep.reports.bench import run_bench

    def sizes_of(flag, text):
        try:
            sizes = [int(v) for v in text.split(",")] if text else None
        except ValueError:
            raise InputError(f"{flag} {text!r}: expected a comma list of integers") from None
        if sizes and min(sizes) < 1:
            raise InputError(f"{flag} must be positive")
        return sizes

    sizes, insect_sizes = sizes_of("--sizes", args.sizes), sizes_of("--insect-sizes", args.insect_sizes)
    if args.steps is not None and args.steps < 1:
        raise InputError("--steps must be positive")
    print(run_bench(args.quick, args.out, args.steps, sizes, [w for w in args.skip.split(",") if w],
                    insect_sizes=insect_sizes))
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


def _cmd_stability(args):
    from cmsweep.config.spec import SPEC_KEYS, sweep_from
    from cmsweep.experiments import stability
    from cmsweep.reports.stability import format_table, write_rows

    if args.settle < stability.ORBIT_SAMPLES + 1 or args.max_period < 1:
        raise InputError(f"--settle must be above {stability.ORBIT_SAMPLES} and --max-period at least 1")
    options = _experiment_options(args, SPEC_KEYS)
    options["ics"] = 1
    sweep = sweep_from(args.spec, options, default_preset="fig4")
    varied = sweep.varied()
    axis = args.axis or ("a" if "a" in varied or not varied else varied[0])
    if axis not in sweep.axes:
        raise InputError(f"--axis {axis}: not an axis of this sweep; axes: {', '.join(sweep.axes)}")
    axis = "eps1" if axis == "eps" else axis
    out = pathlib.Path(args.out) if args.out else None
    if out is not None and (out.exists() and not out.is_dir() or not out.exists() and not out.parent.is_dir()):
        raise InputError(f"cannot write {out}: not a directory, or its parent does not exist")
    rows, samples = stability.analyse_sweep(sweep, args.orbits, args.settle, args.max_period, jacobian=args.jacobian)
    if args.json:
        for row in rows:
            print(json.dumps(row))
    else:
        print(format_table(rows, axis))
    if out is not None:
        from cmsweep.reports.plots import bifurcation_figure
        out.mkdir(parents=True, exist_ok=True)
        write_rows(rows, out / "stability.jsonl")
        bifurcation_figure(rows, samples, axis, out / "bifurcation.png",
                           title=f"{sweep.name}: rule {sweep.setup.rule}, {sweep.setup.sensor} sensor")
        if not args.json:
            print(f"wrote {out}/stability.jsonl and {out}/bifurcation.png")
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


COMMANDS = {"stability": _cmd_stability, "run": _cmd_run, "grid": _cmd_grid, "explore": _cmd_explore, "reproduce": _cmd_reproduce, "search": _cmd_search,
            "render": _cmd_render, "verify": _cmd_verify, "behaviour": _cmd_behaviour, "bench": _cmd_bench, "lyap": _cmd_lyap,
            "classify": _cmd_classify, "itinerancy": _cmd_itinerancy, "gcm": _cmd_coupled_map, "cml": _cmd_coupled_map}
