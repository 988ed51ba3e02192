"""The command line's arguments: one parser per command, with its help. Nothing here runs."""

import argparse

from cmsweep.errors import InputError
from cmsweep.config.presets import PRESETS
from cmsweep.config.spec import add_flags
from cmsweep.model.body import available_models
from cmsweep.model.interface import GAIN_NAMES

DESCRIPTION = "cmsweep: N logistic-map chaos elements driving a MuJoCo body, thousands of instances at once."
EXAMPLES = """examples:
  python -m cmsweep grid --a 1.3:1.8 --eps 0:0.5          the Fig. 7 maps -> results/fig7/
  python -m cmsweep grid --spec sweeps/fig4.toml --ics 8  a paper experiment, 8 ICs per cell
  python -m cmsweep run --preset fig5 --out fig5.parquet  one instance: trace + plot
  python -m cmsweep reproduce --quick --out report/       the paper's claims as measured shares
  python -m cmsweep search --space sweeps/search/muscle_joint.toml --budget 512 --out s/
                                                           the free choices searched against the claims
"""
BACKEND_HELP = ("mjx: JAX/MJX, float32, batched on the default device; warp: the same with MuJoCo Warp's "
                "kernels (the warp extra; for bodies with contacts); mujoco: MuJoCo C on all cores, "
                "float64, batched; reference: one instance at a time, MuJoCo C + NumPy float64")
DETERMINISTIC_HELP = ("XLA's deterministic GPU ops: a rerun gives the same bits (default: GPU reruns differ by "
                      "float32 rounding, which chaos grows); about 4x slower at the grid's batch on an H100")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line, exit 2 (argparse would print the whole usage)
        raise InputError(message)


class _Help(argparse.RawDescriptionHelpFormatter):
    """Every flag's default in its help: written there where it is not the parser's (a preset's
    value, the device's choice), appended as "(default X)" otherwise, "(default: none)" for an
    optional value that is simply not used unless given."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or not action.option_strings or action.default is argparse.SUPPRESS
                or action.nargs == 0):                 # switches (store_true, ...): their help says what they do
            return text
        return f"{text} (default: none)" if action.default is None else f"{text} (default {action.default})"


def parse_seeds(text):
    """--seeds N (seeds 0..N-1) or LO:HI (HI excluded) -> range: the one spelling of every command."""
    try:
        lo, hi = (0, int(text)) if ":" not in str(text) else (int(v) for v in str(text).split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected N or LO:HI (whole numbers, HI excluded)") from None
    if lo < 0 or hi <= lo:
        raise argparse.ArgumentTypeError(f"{text}: need 0 <= LO < HI")
    return range(lo, hi)


SEEDS_HELP = "the initial conditions: N (seeds 0..N-1) or LO:HI, HI excluded"



def _experiment_flags(p, grid_syntax, default_preset="fig7"):
    """The flags of an experiment, shared by run and grid: grid takes grid syntax (lo:hi:step,
    lists), run single numbers."""
    value = str if grid_syntax else float
    how = "; grid syntax: lo:hi (step 0.05), lo:hi:step, a value or a comma list" if grid_syntax else ""
    preset = f"default {default_preset}"
    p.add_argument("--preset", choices=sorted(PRESETS), help=f"start from a paper experiment, flags override it ({preset})")
    p.add_argument("--model", help="body: " + ", ".join(available_models()) + " (default: the preset's)")
    p.add_argument("--rule", help="update rule A, B or C, eqs 4-6 (default: the preset's)")
    p.add_argument("--sensor", help="sensor the elements read, the body's: tension, length, angle (default: the preset's)")
    axes = " (default: the preset's; Fig. 7's 1.3:1.8 for the fig7 preset)" if grid_syntax else " (default: the preset's)"
    p.add_argument("--a", type=value, help="logistic-map parameter a" + how + axes)
    p.add_argument("--eps", type=value, help="eps1 = eps2, one value" + (" or axis" if grid_syntax else "") + how +
                   (" (default: the preset's; Fig. 7's 0:0.5 for the fig7 preset)" if grid_syntax else " (default: the preset's)"))
    p.add_argument("--eps1", type=value, help="GCM-like coupling eps1" + how + " (default: the preset's, or --eps)")
    p.add_argument("--eps2", type=value, help="CML-like coupling eps2" + how + " (default: the preset's, or --eps)")
    for name in GAIN_NAMES:
        p.add_argument("--" + name.replace("_", "-"), dest=name, type=value,
                       help=f"interface {name}, eqs 7-10" + how + " (default: the preset's)")
    p.add_argument("--steps", type=int, help="chaos steps (default 310)")
    p.add_argument("--tc", type=float, help="chaos period in s (default: the body's)")
    add_flags(p, grid_syntax)                  # --reading, --body.NAME (and grid's --map)


def _add_run(sub):
    p = sub.add_parser("run", help="one instance: its per-step trace (parquet) and a trajectory/cluster plot",
                       description="One instance of an experiment (default: the Fig. 4 preset).")
    _experiment_flags(p, grid_syntax=False, default_preset="fig4")
    p.add_argument("--seed", type=int, default=0, help="initial u ~ U(0, 1) from this seed")
    p.add_argument("--backend", default="auto", help=BACKEND_HELP + "; auto (default): mjx on a GPU, else mujoco")
    p.add_argument("--out", required=True, help="output parquet file; the plot goes beside it (.png)")
    p.add_argument("--no-plot", action="store_true", help="write no plot")


def _add_grid(sub):
    p = sub.add_parser("grid", help="a sweep over (a, eps, gains) x ICs: parquet rows and the Fig. 7 maps",
                       description="A sweep: every cell of the grid times --ics initial conditions, in chunks "
                                   "written as they finish; the same command resumes an interrupted sweep.",
                       epilog="Writes OUT/instances.parquet (one row per instance), OUT/cells.parquet (one row "
                              "per cell), OUT/traces.parquet (each instance's trace), OUT/fig7.png, OUT/orbit_diagram.png "
                              "(where a is swept), OUT/explore.html "
                              "(the interactive explorer) and OUT/run.json.")
    p.add_argument("--spec", help="sweep spec TOML (sweeps/NAME.toml); flags override it")
    _experiment_flags(p, grid_syntax=True)
    p.add_argument("--ics", type=int, help="initial conditions per cell (default 10)")
    p.add_argument("--seed", type=int, help="IC k of every cell uses seed + k (default 0)")
    p.add_argument("--no-tangent", dest="tangent", action="store_const", const=False,
                   help="skip the whole system's exponent (faster)")
    p.add_argument("--no-traces", dest="traces", action="store_false",
                   help="keep no traces.parquet (the explorer then shows maps and tables, no plots)")
    p.add_argument("--no-explore", dest="explore", action="store_false",
                   help="write no explore.html (`python -m cmsweep explore DIR` builds it later)")
    p.add_argument("--backend", default="auto", help=BACKEND_HELP + "; auto (default): mjx on a GPU, else mujoco")
    p.add_argument("--chunk", type=int, help="instances per chunk (default: 32768 per GPU, 16 per core on a CPU)")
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
    p.add_argument("--seeds", type=parse_seeds, help=SEEDS_HELP + " (default 0:32, 0:8 with --quick)")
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
    p.add_argument("--seeds", type=parse_seeds, default=range(1000, 1008),
                   help=SEEDS_HELP + " (default 1000:1008, apart from reproduce's 0:32)")
    p.add_argument("--population", type=int, help="candidates per generation (default: the space's, else 32)")
    p.add_argument("--seed", type=int, default=0, help="the optimiser's seed")
    p.add_argument("--backend", default="auto", help=BACKEND_HELP + " (default auto)")
    p.add_argument("--overwrite", action="store_true", help="start again in DIR")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)


def _add_render(sub):
    p = sub.add_parser("render", help="a GIF of one instance of a sweep spec, rendered offscreen",
                       description="Renders the first cell of a spec with MuJoCo's offscreen renderer "
                                   "(OSMesa; MUJOCO_GL=egl on a GPU).")
    p.add_argument("--spec", required=True, help="sweep spec (sweeps/NAME.toml); its first cell is shown")
    p.add_argument("--ic", type=int, default=0, help="initial condition index, seed = spec seed + ic")
    p.add_argument("--steps", type=int, help="chaos steps (default: the spec's)")
    p.add_argument("--every", type=int, default=3, help="a frame every N physics steps")
    p.add_argument("--out", required=True, help="output .gif")


def _add_verify(sub):
    p = sub.add_parser("verify", help="MJX (or warp) against the float64 reference on a set of presets; exit 1 on failure",
                       description="One chaos step from a shared state, the horizon of agreement of the "
                                   "closed loops, and ensemble statistics.")
    p.add_argument("--cases", default="fig3,fig4,fig5,fig6", help="comma list of presets")
    p.add_argument("--seeds", type=parse_seeds, default=range(4), help=SEEDS_HELP + " (default 4)")
    p.add_argument("--steps", type=int, default=310, help="chaos steps of each run")
    p.add_argument("--backend", default="mjx", choices=("mjx", "warp"), help="which MJX implementation (default mjx)")


def _add_behaviour(sub):
    p = sub.add_parser("behaviour", help="section 3.1.2's claims as fractions over seeds",
                       description="Rhythm early and late, onset, clusters for the presets of Figs 3-6.")
    p.add_argument("--seeds", type=parse_seeds, default=range(20), help=SEEDS_HELP + " (default 20)")
    p.add_argument("--backend", default="reference", help=BACKEND_HELP + " (default reference)")
    p.add_argument("--measures", action="store_true",
                   help="also the class, the paper's Lyapunov verdict and the whole system's exponent (MJX)")


def _add_bench(sub):
    from cmsweep.reports.bench import WORKLOADS
    p = sub.add_parser("bench", help="throughput table on the default device",
                       description="Instance-steps per second of each backend and workload, side by side.")
    p.add_argument("--quick", action="store_true", help="small batches and fewer workloads: a check that it runs")
    p.add_argument("--out", help="also write OUT.csv and OUT.json")
    p.add_argument("--steps", type=int, help="chaos steps per rollout (default 310; the insect 353)")
    p.add_argument("--sizes", help="comma list of rollout batch sizes (default: by device)")
    p.add_argument("--insect-sizes", help="comma list of the insect's MJX and warp batch sizes (default: by device)")
    p.add_argument("--skip", default="", help="comma list of workloads to leave out: " + ", ".join(WORKLOADS) +
                   " (default: none)")
    p.add_argument("--deterministic", action="store_true", help=DETERMINISTIC_HELP)


def _add_lyap(sub):
    p = sub.add_parser("lyap", help="Lyapunov spectrum of a time series (TISEAN lyap_spec's method)",
                       description="The Lyapunov spectrum of one series by TISEAN lyap_spec's method (delay "
                                   "embedding, local affine fits on the k nearest neighbours, Gram-Schmidt), "
                                   "printed like lyap_spec's last line; exit 1 where the fit is singular.")
    p.add_argument("file", help="one-column text file, or a parquet file with --column")
    p.add_argument("-m", type=int, default=2, help="embedding dimension (default 2)")
    p.add_argument("-k", type=int, default=30, help="number of nearest neighbours (default 30)")
    p.add_argument("--column", help="parquet column name (e.g. x), or a text file's column number (1 = first)")
    p.add_argument("--backend", choices=("numpy", "jax"), default="numpy",
                   help="numpy: float64 reference; jax: the batched float32 estimator (default numpy)")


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


def _add_stability(sub):
    p = sub.add_parser("stability", help="fixed points and periodic orbits of the chaos-step map, their multipliers",
                       description="Per cell of a preset or spec (default: the Fig. 4 preset): the rest state's fixed "
                                   "point and the orbit a run settles near, found by Newton on the map of one chaos "
                                   "step (MuJoCo C, float64; Jacobian by central differences, or --jacobian jvp); the leading multiplier "
                                   "mu and what it means for motion: swing (real, < -1), rotation (complex, |mu| > 1), "
                                   "lean (real, > 1), none (|mu| < 1). Scripted events (Fig. 12's obstacle) do not fire.",
                       epilog="Prints a table; --json prints one JSON object a line instead; --out DIR writes "
                              "DIR/stability.jsonl and DIR/bifurcation.png (leading |mu| against --axis above the "
                              "orbit diagram of the runs' late x and y).")
    p.add_argument("--spec", help="sweep spec TOML (sweeps/NAME.toml); flags override it")
    _experiment_flags(p, grid_syntax=True, default_preset="fig4")
    p.add_argument("--seed", type=int, help="the runs' initial u from this seed (default 0)")
    p.add_argument("--no-orbits", dest="orbits", action="store_false",
                   help="only the rest state (no run, no periodic orbit)")
    p.add_argument("--settle", type=int, default=300, help="chaos steps of the run before its orbit is sought (default 300)")
    p.add_argument("--max-period", type=int, default=16, help="longest orbit period sought, in chaos steps (default 16)")
    p.add_argument("--axis", help="the figure's x axis: a swept key (default a, else the first swept one)")
    p.add_argument("--jacobian", choices=("fd", "jvp"), default="fd",
                   help="the multipliers' Jacobian: fd, central differences on MuJoCo C (float64); jvp, forward-mode "
                        "autodiff of the same map on MJX (float32, batched on the default device; hinge and slide "
                        "joints only)")
    p.add_argument("--json", action="store_true", help="print one JSON object a line instead of the table")
    p.add_argument("--out", help="also write DIR/stability.jsonl and DIR/bifurcation.png")


def _add_coupled_map(sub, kind, eq):
    p = sub.add_parser(kind, help=f"the pure {kind.upper()} {eq}: cluster count and phase",
                       description=f"Kaneko's {'globally coupled map' if kind == 'gcm' else 'coupled map lattice'}, "
                                   f"{eq} of the paper, with no body: the number of clusters each initial condition "
                                   f"ends in and the phase they make (coherent, ordered, partially ordered, turbulent).")
    p.add_argument("--a", type=float, required=True, help="logistic-map parameter a, in (0, 2]")
    p.add_argument("--eps", type=float, required=True, help="coupling eps, in [0, 1]")
    p.add_argument("--n", type=int, default=12, help="number of elements")
    p.add_argument("--seed", type=int, default=0, help="first seed; --ics seeds from here")
    p.add_argument("--ics", type=int, default=1, help="initial conditions (the phase needs several)")
    p.add_argument("--steps", type=int, default=3000, help="iterations before the clusters are counted")
    p.add_argument("--tol", type=float, default=1e-3, help="cluster tolerance on |x_i - x_j|")


def parser():
    p = _Parser(prog="python -m cmsweep", description=DESCRIPTION, epilog=EXAMPLES,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    from cmsweep import __version__
    p.add_argument("--version", action="version", version=f"cmsweep {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    for add in (_add_run, _add_grid, _add_explore, _add_reproduce, _add_search, _add_render, _add_verify, _add_behaviour,
                _add_bench, _add_lyap, _add_classify, _add_itinerancy, _add_stability):
        add(sub)
    _add_coupled_map(sub, "gcm", "eq. (2)")
    _add_coupled_map(sub, "cml", "eq. (1)")
    return p
