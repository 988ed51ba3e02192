"""Search of the muscles' peak force F0 (the paper gives no muscle strength) over every
muscle-joint claim of cmsweep.experiments.claims.

F0 scales by f in all four muscle bodies alike (MuJoCo muscle gainprm[2] = biasprm[2] = force),
and the tension sensor's normalisation (-0.4 F0, muscle_joint*.toml) with it, so the fed-back
tension stays relative to the muscle's own strength. Each f runs the claims on the float64
reference backend over the report's ICs and is scored by each claim's predicate (the report's own
measures).

    python -m analysis.strength_search --out analysis/results/searches/strength_search.csv [--factors 0.5,0.75,1,1.5,2]
"""

import copy
import dataclasses

from cmsweep.experiments.claims import CLAIMS

from analysis.claim_search import main


def stronger(body, f):
    """The body with every muscle's F0 scaled by f (a copy of its model)."""
    model = copy.copy(body.mj_model)
    model.actuator_gainprm[:, 2] *= f
    model.actuator_biasprm[:, 2] *= f
    spec = body.sensors["tension"]
    sensors = dict(body.sensors, tension=dataclasses.replace(spec, scale=spec.scale * f))
    return dataclasses.replace(body, mj_model=model, sensors=sensors)


if __name__ == "__main__":
    main([c for c in CLAIMS if c.experiment().model.startswith("muscle_joint")], stronger, "0.5,0.75,1,1.5,2",
         __doc__.splitlines()[0])
