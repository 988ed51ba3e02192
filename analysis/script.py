"""What the claim scripts of analysis/ share: their parser's common options, the muscle-joint
claims' runs they step, and how they write a Markdown table."""

import argparse
import pathlib


def parser(doc, seeds, results):
    """A script's parser: described by its docstring's first line, with --seeds (initial
    conditions, lo:hi or a comma list; default `seeds`) and --out (default
    analysis/results/RESULTS)."""
    p = argparse.ArgumentParser(description=(doc or "").split("\n")[0])
    p.add_argument("--seeds", default=seeds, help=f"initial conditions, lo:hi or a comma list (default {seeds})")
    p.add_argument("--out", default=f"analysis/results/{results}", help="the folder written (default %(default)s)")
    return p


def write_markdown(out, name, lines):
    """lines as OUT/NAME (the folder made where missing), and printed."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def add_claims_option(p):
    """--claims: a comma list of claim keys (default: the muscle-joint claims)."""
    p.add_argument("--claims", default=None, help="comma list (default: the muscle-joint claims)")


def claim_bodies(claims_arg):
    """(claim key, role, sweep, body) for each claim of `claims_arg` (a comma list, None: the
    muscle-joint claims), role "main" with the claim's body and "baseline" with its baseline body
    where it has one; sweep.setup and sweep.instances(n_elements, seeds) give its runs."""
    from cmsweep.experiments.claims import CLAIMS, MUSCLE_CLAIMS
    from cmsweep.experiments.evaluate import configure
    from cmsweep.model.body import load_body

    keys = claims_arg.split(",") if claims_arg else list(MUSCLE_CLAIMS)
    claims = {c.key: c for c in CLAIMS}
    for key in keys:
        claim = claims[key]
        for role, model in (("main", None), ("baseline", claim.baseline_model)):
            if role == "baseline" and model is None:
                continue
            sweep = configure(claim, {}, model)
            yield key, role, sweep, load_body(sweep.setup.model, sweep.setup.tc)
