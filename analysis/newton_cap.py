"""The MJX insect with Newton capped at CAP iterations: speed, and x, y against MuJoCo C at 100.
Fig. 14, 8 ICs, 20 chaos steps (README, "Tuning"). load_body caches the Body, so run one cap per
process:  for c in 100 30 15 8; do python analysis/newton_cap.py $c; done"""
import sys
import time

import numpy as np

from cmsweep.model.body import load_body
from cmsweep.engine.reference import run_exact
from cmsweep.model.params import Setup, stack
from cmsweep.experiments.presets import PRESETS
from cmsweep.engine.mjx import make_rollout

B, STEPS = 8, 20
e = PRESETS["fig14"]
ref_body = load_body(e.model)
setup = Setup(ref_body.name, e.rule, e.sensor, STEPS)
plist = [e.params(s, ref_body.n_elements) for s in range(B)]
c_xy = np.stack([run_exact(ref_body, setup, p).xy for p in plist])
cap = int(sys.argv[1])
body = load_body(e.model)              # the same cached Body: C above ran at MuJoCo's 100
body.mj_model.opt.iterations = cap
run = make_rollout(body, setup)
run(stack(plist))                      # compile
t = time.perf_counter()
xy = run(stack(plist)).xy
wall = time.perf_counter() - t
dev = np.abs(xy - c_xy).max(axis=(0, 2))
first_1mm = int(np.argmax(dev > 1e-3)) if (dev > 1e-3).any() else STEPS
print(f"cap {cap:4d}: {B * STEPS * body.substeps / wall:9.1f} inst-steps/s  vs C: step1 {dev[0]:.2e} "
      f"step5 {dev[4]:.2e} step10 {dev[9]:.2e} first>1mm {first_1mm}", flush=True)
