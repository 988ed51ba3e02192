"""Section 3.1.2 of the paper as measured fractions over seeds (`python -m cmsweep behaviour`).

Per run (310 chaos steps): rhythmicity of (x, y) early (steps 10-110) and late (150-310), the
onset step of lasting rhythm (cmsweep.measures.rhythm.rhythm_onset), the number of element clusters at
the end, and (with --measures) the orderliness class, the paper's time-series Lyapunov verdict
and the tangent-space exponent of the whole system. Rhythmic: rhythmicity >= rhythm.RHYTHMIC.
"""

import numpy as np

from cmsweep.model.body import load_body
from cmsweep.engine import simulate
from cmsweep.model.params import Setup
from cmsweep.model.trace import unstack_trace
from cmsweep.config.presets import PRESETS
from cmsweep.measures.clusters import count_clusters
from cmsweep.measures.table import analyse
from cmsweep.measures.rhythm import RHYTHMIC, rhythm_onset, rhythmicity

CASES = {
    "fig3": "no feedback: chaotic, no clusters",
    "fig4": "tension Type-A: chaotic first, then rhythmic, clustered",
    "fig5": "length Type-B: rhythmic from the start",
    "fig6": "length Type-A: rhythmic, direction switches",
}


def ensemble(name, seeds, backend, n_steps=310, tangent=False):
    """(body, batched Trace) of preset `name` over the initial conditions of `seeds`."""
    e = PRESETS[name]
    body = load_body(e.model)
    plist = [e.params(s, body.n_elements) for s in seeds]
    return body, simulate(body, Setup(e.model, e.rule, e.sensor, n_steps), plist, backend, tangent)


def traces(name, seeds, backend, n_steps=310, tangent=False):
    _, batch = ensemble(name, seeds, backend, n_steps, tangent)
    return [unstack_trace(batch, k) for k in range(len(seeds))]


def summarise(runs):
    early = np.array([rhythmicity(t.xy, 10, 110) for t in runs])
    late = np.array([rhythmicity(t.xy, 150) for t in runs])
    onset = np.array([rhythm_onset(t.xy) for t in runs])
    clusters = np.array([count_clusters(t.u_out) for t in runs])
    r_late = late >= RHYTHMIC
    return {
        "n": len(runs),
        "rhythmic_early": int((early >= RHYTHMIC).sum()),
        "rhythmic_late": int(r_late.sum()),
        "median_onset": float(np.median(onset[onset >= 0])) if (onset >= 0).any() else float("nan"),
        "median_r_early": float(np.median(early)),
        "median_r_late": float(np.median(late)),
        "median_clusters": float(np.median(clusters)),
        "clustered": int((clusters < 12).sum()),
    }


def table(seeds, backend):
    lines = [f"{'case':<5} {'claim':<55} {'rhythmic early':>14} {'late':>6} {'onset':>6} "
             f"{'r early/late':>12} {'clusters':>8} {'clustered':>9}"]
    for name, claim in CASES.items():
        s = summarise(traces(name, seeds, backend))
        lines.append(f"{name:<5} {claim:<55} {s['rhythmic_early']:>8}/{s['n']:<5} {s['rhythmic_late']:>3}/{s['n']:<3}"
                     f"{s['median_onset']:>6.0f} {s['median_r_early']:>6.2f}/{s['median_r_late']:<5.2f}"
                     f"{s['median_clusters']:>8.0f} {s['clustered']:>5}/{s['n']}")
    return "\n".join(lines)


def measures_table(seeds):
    """Class counts, the paper's time-series verdict and the tangent exponent per case (MJX)."""
    lines = [f"{'case':<5} {'A/B/C':>9} {'median onset s':>14} {'TS ordered':>10} {'TS singular':>11} "
             f"{'TS lmax med':>11} {'true lmax med':>13} {'true <= delta':>13} {'sign agree':>10}"]
    for name in CASES:
        body, batch = ensemble(name, seeds, "mjx", tangent=True)
        m = analyse(batch, body.tc)
        n = len(seeds)
        cls = m["order_class"]
        abc = "/".join(str(int((cls == c).sum())) for c in "ABC")
        onset = np.nanmedian(m["order_onset_s"]) if np.isfinite(m["order_onset_s"]).any() else float("nan")
        agree = int((m["ordered"] == m["true_ordered"]).sum())
        lines.append(f"{name:<5} {abc:>9} {onset:>14.1f} {int(m['ordered'].sum()):>6}/{n:<3} "
                     f"{int(m['lyap_singular'].sum()):>7}/{n:<3} {np.nanmedian(m['lyap_max']) if np.isfinite(m['lyap_max']).any() else float('nan'):>11.3f} "
                     f"{np.nanmedian(m['lyap_true']):>13.3f} {int(m['true_ordered'].sum()):>9}/{n:<3} {agree:>6}/{n}")
    return "\n".join(lines)

