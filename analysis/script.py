"""What the claim scripts of analysis/ share: their parser's common options and how they write a
Markdown table."""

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
