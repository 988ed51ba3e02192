"""Agreement of the batched MJX engine (its jax or warp implementation) with the reference backend
(MuJoCo C, float64).

Three checks per instance:
  one_step   from the same state (reached by the reference backend after `warmup` chaos steps) and the
             same motor commands, one chaos step of physics (Tc/dt substeps): max |dq| over
             qpos, qvel and muscle activations;
  horizon    closed loop from the same initial u: the number of chaos steps before the (x, y)
             traces first differ by more than `xy_tol` (chaos separates float32 from float64);
  stats      over the whole run (steps >= 10): range of x and y, mean |x|, mean |y|, and the
             dominant period (measures.rhythm, rounded to whole chaos steps; 0 without rhythm).
Once chaos has separated the two traces, one run may settle into a rhythm a few steps before the
other, so single-run statistics are shown but judged per case over its seeds: the seed means of
range and mean |x|, |y| within STAT_RTOL, and the most common dominant period equal.
"""

import dataclasses
import functools

import jax
import numpy as np

from cmsweep.engine import reference
from cmsweep.engine._mjx import mjx
from cmsweep.model.body import load_body
from cmsweep.model.interface import motor_command
from cmsweep.model.params import Setup
from cmsweep.model.trace import unstack_trace
from cmsweep.config.presets import PRESETS
from cmsweep.measures.rhythm import rhythm_peak
from cmsweep.engine import simulate
from cmsweep.engine.mjx import Impl, physics_chaos_step, warp_sizes
from cmsweep.engine.mjx_models import put_model

# Thresholds: float32 physics over one chaos step stays within ~1e-5 of float64 (measured);
# 1e-4 leaves room for other cards. xy_tol = 1 mm is ~1 % of the link's swing.
ONE_STEP_TOL = 1e-4
# Bodies with contacts (the insect): the soft-contact solve amplifies float32 rounding; one chaos
# step (17 substeps in contact) of MJX stayed within 2e-3 of MuJoCo C (measured on CPU, elliptic
# cones), so 1e-2 here. Their closed-loop statistics are shown, not judged: a walking robot's
# direction is chaotic, and a few seeds do not pin its distribution (compare grids instead).
ONE_STEP_TOL_CONTACT = 1e-2
MIN_HORIZON_CONTACT = 5
XY_TOL = 1e-3
MIN_HORIZON = 10
STAT_RTOL = 0.25


@dataclasses.dataclass
class Agreement:
    name: str
    seed: int
    one_step: float
    horizon: int
    n_steps: int
    stats_ref: dict
    stats_mjx: dict
    contacts: bool = False

    @property
    def ok(self):
        tol, h = (ONE_STEP_TOL_CONTACT, MIN_HORIZON_CONTACT) if self.contacts else (ONE_STEP_TOL, MIN_HORIZON)
        return self.one_step <= tol and self.horizon >= min(h, self.n_steps)


def run_statistics(xy, skip=10):
    w = xy[skip:]
    r, period = (v.item() for v in rhythm_peak(xy, skip))
    period = int(round(period)) if np.isfinite(period) else 0      # whole steps, so a mode exists
    return {"range_x": float(np.ptp(w[:, 0])), "range_y": float(np.ptp(w[:, 1])),
            "mean_abs_x": float(np.mean(np.abs(w[:, 0]))), "mean_abs_y": float(np.mean(np.abs(w[:, 1]))),
            "rhythmicity": r, "period": period}


def ensemble_statistics(stats):
    """Seed means of the amplitude statistics and the most common period, over one case's runs."""
    out = {k: float(np.mean([s[k] for s in stats])) for k in ("range_x", "range_y", "mean_abs_x", "mean_abs_y")}
    periods = [s["period"] for s in stats]
    out["period"] = max(set(periods), key=periods.count)
    return out


def statistics_agree(a, b):
    for key in ("range_x", "range_y", "mean_abs_x", "mean_abs_y"):
        scale = max(abs(a[key]), abs(b[key]), 1e-6)
        if abs(a[key] - b[key]) > STAT_RTOL * scale:
            return False
    return a["period"] == b["period"]


def cases_agree(results):
    """Per case name: (ensemble reference, ensemble mjx, agree)."""
    out = {}
    for name in dict.fromkeys(r.name for r in results):
        rs = [r for r in results if r.name == name]
        ec, em = ensemble_statistics([r.stats_ref for r in rs]), ensemble_statistics([r.stats_mjx for r in rs])
        out[name] = (ec, em, True if rs[0].contacts else statistics_agree(ec, em))
    return out


def all_ok(results):
    return all(r.ok for r in results) and all(ok for _, _, ok in cases_agree(results).values())


@functools.lru_cache(maxsize=None)
def _mjx_chaos_step(body, impl=Impl()):
    def step(mx, d, ctrl):
        with jax.default_matmul_precision("highest"):
            return physics_chaos_step(mx, body, d, ctrl, impl)[0]
    return jax.jit(step)


def one_step_error(body, setup, params, warmup=5, backend="mjx"):
    """Max abs difference of (qpos, qvel, act) after one chaos step from a shared state."""
    data = reference.new_data(body)
    u = np.asarray(params.u0, np.float64)
    g = params.gains
    for _ in range(warmup):   # reach a moving state with open-loop commands of the run's own u
        reference.physics_chaos_step(body, data, motor_command(u, g))
        u = 1.0 - params.a * u**2
    ctrl = motor_command(u, g)
    impl = Impl("warp", 1) if backend == "warp" else Impl()
    mx = put_model(body.mj_model, impl.name)
    sizes = warp_sizes(1) if backend == "warp" else {}
    dx = mjx.put_data(body.mj_model, data, impl=impl.name, **sizes)
    dx = _mjx_chaos_step(body, impl)(mx, dx, np.asarray(ctrl, np.float32))
    reference.physics_chaos_step(body, data, ctrl)
    return max(float(np.max(np.abs(np.asarray(getattr(dx, f)) - getattr(data, f))))
               for f in ("qpos", "qvel", "act") if getattr(data, f).size)


def horizon(xy_a, xy_b, tol=XY_TOL):
    bad = np.flatnonzero(~(np.abs(xy_a - xy_b).max(axis=1) <= tol))
    return int(bad[0]) if len(bad) else len(xy_a)


def verify(presets=("fig3", "fig4", "fig5", "fig6"), seeds=(0, 1), n_steps=310, backend="mjx"):
    """Run every (preset, seed) on the reference and on `backend` (mjx or warp), which runs each
    preset as one batch."""
    results = []
    for name in presets:
        e = PRESETS[name]
        setup = Setup(e.model, e.rule, e.sensor, n_steps)
        body = load_body(e.model)
        contacts = bool(np.any((body.mj_model.geom_contype | body.mj_model.geom_conaffinity) != 0))
        plist = [e.params(s, body.n_elements) for s in seeds]
        batch = simulate(body, setup, plist, backend)
        for k, (seed, p) in enumerate(zip(seeds, plist)):
            ref = simulate(body, setup, p, "reference")
            mjx_run = unstack_trace(batch, k)
            sc, sm = run_statistics(ref.xy), run_statistics(mjx_run.xy)
            results.append(Agreement(name, seed, one_step_error(body, setup, p, backend=backend), horizon(ref.xy, mjx_run.xy),
                                     n_steps, sc, sm, contacts))
    return results


def format_table(results):
    head = (f"{'case':<6} {'seed':>4} {'1-step |dq|':>11} {'horizon':>8} "
            f"{'range x ref/mjx':>16} {'mean|x| ref/mjx':>16} {'period ref/mjx':>14} {'r ref/mjx':>10}  ok")
    lines = [head]
    for r in results:
        c, m = r.stats_ref, r.stats_mjx
        lines.append(f"{r.name:<6} {r.seed:>4} {r.one_step:>11.2e} {r.horizon:>4}/{r.n_steps:<3} "
                     f"{c['range_x']:>7.3f}/{m['range_x']:<7.3f} {c['mean_abs_x']:>7.4f}/{m['mean_abs_x']:<7.4f}  "
                     f"{c['period']:>5}/{m['period']:<5} {c['rhythmicity']:>4.2f}/{m['rhythmicity']:<4.2f}  "
                     f"{'yes' if r.ok else 'NO'}")
    lines.append("")
    lines.append(f"{'case':<6} {'seed-mean range x ref/mjx':>26} {'range y':>15} {'mean|x|':>15} "
                 f"{'mean|y|':>15} {'modal period':>12}  ok")
    for name, (c, m, ok) in cases_agree(results).items():
        lines.append(f"{name:<6} {c['range_x']:>17.3f}/{m['range_x']:<8.3f} {c['range_y']:>7.3f}/{m['range_y']:<7.3f} "
                     f"{c['mean_abs_x']:>7.4f}/{m['mean_abs_x']:<7.4f} {c['mean_abs_y']:>7.4f}/{m['mean_abs_y']:<7.4f} "
                     f"{c['period']:>5}/{m['period']:<6}  {'yes' if ok else 'NO'}"
                 + ("  (contacts: not judged)" if any(r.contacts for r in results if r.name == name) else ""))
    return "\n".join(lines)
