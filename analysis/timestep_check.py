"""The muscle-joint claims judged at other physics time steps: is a verdict the body's, or the
integrator's?

    python -m analysis.timestep_check --dt 0.01,0.005,0.0025 --seeds 0:32 --out analysis/timestep

For each time step the muscle-joint MJCFs (all variants) are copied with that `timestep` into a
scratch folder of body descriptions, and each candidate (the committed body; the best of a search,
given with --choices) is judged on the ten muscle-joint claims there, MuJoCo C float64 (`mujoco`).
Tc stays 0.21 s, so a chaos step is 0.21 / dt physics steps. One JSON per (dt, candidate, claim),
kept: the command resumes.
"""

import argparse
import json
import pathlib
import re
import shutil
import tempfile

from cmsweep.reports.reproduce import parse_seeds

CANDIDATE_FILES = {"best_dt0.01": "analysis/searches/muscle_joint_stable/best.json"}


def _descriptions_at(dt, folder):
    import cmsweep.model.body as body_module
    src = body_module.MJCF_DIR
    shutil.copytree(src, folder)
    for f in folder.glob("muscle_joint*.xml"):
        text, n = re.subn(r'<option timestep="[0-9.e-]+"', f'<option timestep="{dt}"', f.read_text())
        assert n == 1, f
        f.write_text(text)
    return folder


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--dt", default="0.01,0.005,0.0025")
    p.add_argument("--seeds", default="0:32")
    p.add_argument("--out", default="analysis/timestep")
    args = p.parse_args()
    import cmsweep.model.body as body_module
    from cmsweep.experiments.claims import MUSCLE_CLAIMS
    from cmsweep.experiments.evaluate import evaluate
    from cmsweep.reports.reproduce import CLAIMS

    seeds = parse_seeds(args.seeds)
    out = pathlib.Path(args.out)
    candidates = {"committed": {}} | {k: json.loads(pathlib.Path(v).read_text())["choices"]
                                       for k, v in CANDIDATE_FILES.items()}
    claims = [c for c in CLAIMS if c.key in MUSCLE_CLAIMS]
    own_dir = body_module.MJCF_DIR
    for dt in args.dt.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            body_module.MJCF_DIR = _descriptions_at(dt, pathlib.Path(tmp) / "mjcf")
            body_module.load_body.cache_clear()
            for name, cand in candidates.items():
                for c in claims:
                    f = out / f"dt{dt}" / f"{name}_{c.key}.json"
                    if f.exists():
                        continue
                    j = evaluate([c], [cand], seeds, "mujoco")[0][c.key]
                    f.parent.mkdir(parents=True, exist_ok=True)
                    f.write_text(json.dumps({"dt": float(dt), "candidate": name, "claim": c.key, "share": j.share,
                                             "measured": j.measured, "diverged": j.diverged,
                                             "seeds": [seeds[0], seeds[-1] + 1]}, indent=1))
                    print(dt, name, c.key, f"{j.share:.2f}", j.measured, flush=True)
        body_module.MJCF_DIR = own_dir
        body_module.load_body.cache_clear()


if __name__ == "__main__":
    main()
