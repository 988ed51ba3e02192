"""The device profiles of the full grid's chunk as figures: kernel time per physics step by stage,
and a roofline (from gpu_run's `profile` item; no device needed).

    python -m analysis.profile_figures [--out docs/images]

Reads the committed profiles (PROFILES) and writes OUT/profile_stages.png and OUT/roofline.png.
Each profile holds, per program (with and without the tangent), the device kernels' time summed
by stage over 504 physics steps of 26,010 instances, and XLA's cost analysis of the program, which
counts a loop's body once: its FLOPs and bytes are those of one physics step of the whole batch.
So a physics step's arithmetic intensity is FLOPs / bytes, and its achieved rates are FLOPs and
bytes over the kernels' time of one physics step. The ceilings are the cards' data-sheet peaks
(CARDS): memory bandwidth, and float32 FLOP rate without tensor cores (the program runs float32
at "highest" matmul precision).
"""

import argparse
import json
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RESULTS = pathlib.Path("analysis/results/bench")
# (label, card, file, program): program is the JSON's key, "tangent" or "no_tangent"
PROFILES = (("H100, without the tangent", "H100", "h100_profile_tangent_and_not.json", "no_tangent"),
            ("H100, with the tangent", "H100", "h100_profile_tangent_and_not.json", "tangent"),
            ("H200, with the tangent", "H200", "h200_profile_tangent.json", "tangent"))
# data-sheet peaks: memory bandwidth (B/s) and float32 FLOP/s without tensor cores (SXM cards)
CARDS = {"H100": {"name": "H100 80GB HBM3", "bandwidth": 3.35e12, "fp32": 67e12},
         "H200": {"name": "H200 141GB HBM3e", "bandwidth": 4.8e12, "fp32": 67e12}}


def physics_step(program):
    """One physics step of a profiled program: its kernels' seconds, FLOPs, bytes, launches and
    {stage: seconds}."""
    prof = program["profile"]
    steps = program["physics_steps"]
    return {"kernel_s": prof["kernel_us_per_physics_step"] * 1e-6,
            "flops": program["cost_whole_call"]["flops"], "bytes": program["cost_whole_call"]["bytes accessed"],
            "launches": prof["launches_per_physics_step"],
            "stages": {name: part["ms"] * 1e-3 / steps for name, part in prof["parts"].items()}}


def load(results=RESULTS):
    return [(label, card, physics_step(json.loads((results / f).read_text())[key])) for label, card, f, key in PROFILES]


def short(stage):
    """A stage's name without the profile's explanation in brackets (the ops without a name stack
    named for what they are)."""
    return "ops XLA added (loop-carry copies, rewritten dots)" if stage.startswith("no metadata") \
        else stage.split(" (")[0]


def stages_figure(profiles, out):
    names = list(dict.fromkeys(short(s) for _, _, p in profiles for s in p["stages"]))
    totals = {n: sum(v for s, v in p["stages"].items() if short(s) == n) for _, _, p in profiles for n in names}
    names.sort(key=lambda n: -totals[n])
    fig, ax = plt.subplots(figsize=(9, 3.8))
    colours = plt.get_cmap("tab20")(np.arange(len(names)) % 20)
    for row, (label, _, p) in enumerate(profiles):
        left = 0.0
        for colour, n in zip(colours, names):
            ms = 1e3 * sum(v for s, v in p["stages"].items() if short(s) == n)
            ax.barh(row, ms, left=left, color=colour, label=n if row == 0 else None)
            left += ms
        ax.text(left + 0.03, row, f"{left:.2f} ms, {p['launches']:.0f} launches", va="center", fontsize=8)
    ax.set_yticks(range(len(profiles)), [label for label, _, _ in profiles])
    ax.invert_yaxis()
    ax.set_xlabel("device kernel time per physics step (ms), 26,010 instances")
    ax.set_xlim(0, 1.35 * max(p["kernel_s"] for _, _, p in profiles) * 1e3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, frameon=False)
    ax.set_title("The full grid's chunk on MJX: where the kernels' time goes", fontsize=10)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def roofline_figure(profiles, out):
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    intensity = np.logspace(-2, 3, 200)
    for card, style in (("H100", "-"), ("H200", "--")):
        c = CARDS[card]
        ax.plot(intensity, np.minimum(c["bandwidth"] * intensity, c["fp32"]), style, color="0.4",
                label=f"{c['name']}: {c['bandwidth'] / 1e12:.2f} TB/s, {c['fp32'] / 1e12:.0f} TFLOP/s float32")
    for (label, card, p), marker in zip(profiles, "os^"):
        x = p["flops"] / p["bytes"]
        y = p["flops"] / p["kernel_s"]
        roof = min(CARDS[card]["bandwidth"] * x, CARDS[card]["fp32"])
        ax.plot(x, y, marker, markersize=8, label=f"{label}: {y / roof:.0%} of its roof")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("arithmetic intensity (FLOP per byte, XLA's cost analysis of a physics step)")
    ax.set_ylabel("FLOP/s over the kernels' time")
    ax.set_title("Roofline of the full grid's chunk on MJX (float32)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/images", help="folder of the PNGs (default %(default)s)")
    args = p.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    profiles = load()
    stages_figure(profiles, out / "profile_stages.png")
    roofline_figure(profiles, out / "roofline.png")
    for label, card, prof in profiles:
        x = prof["flops"] / prof["bytes"]
        print(f"{label}: {prof['kernel_s'] * 1e3:.2f} ms a physics step, {x:.2f} FLOP/B, "
              f"{prof['flops'] / prof['kernel_s'] / 1e12:.2f} TFLOP/s, {prof['bytes'] / prof['kernel_s'] / 1e9:.0f} GB/s")
    print(f"wrote {out / 'profile_stages.png'} and {out / 'roofline.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
