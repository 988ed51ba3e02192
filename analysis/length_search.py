"""Search of the length sensor's normalisation for the muscle-joint claims that use it.

The paper gives no sensor normalisation. The bodies map fibre length to s_raw = (L - lmax) / lspan
in [-1, 0] (mjcf/muscle_joint*.toml). Figs 6, 9 and 12 run the length feedback with lower gains
(g_u 0.52-0.82) than Fig. 5 (1.7), and the bodies then settle to a still co-contraction. A narrower
normalisation, s_raw = (L - lmax) / (f * lspan) with f < 1, raises the loop gain of every length
claim alike. Each f runs the claims of cmsweep.experiments.claims that use the length
sensor, scored by each claim's predicate (the report's own measures), over the same ICs as the
report, on the float64 reference backend. The tension claims (Figs 3, 4, 10) do not read this
sensor.

    python -m analysis.length_search --out analysis/results/searches/length_search.csv [--ics 32]
"""

import dataclasses

from cmsweep.config.presets import PRESETS
from cmsweep.experiments.claims import CLAIMS

from analysis.claim_search import main


def narrower(body, f):
    """The body with its length sensor's span scaled by f (offset kept at lmax)."""
    spec = body.sensors["length"]
    sensors = dict(body.sensors, length=dataclasses.replace(spec, scale=spec.scale * f))
    return dataclasses.replace(body, sensors=sensors)


if __name__ == "__main__":
    main([c for c in CLAIMS if PRESETS[c.preset].sensor == "length"], narrower, "1,0.75,0.5,0.35,0.25",
         __doc__.splitlines()[0])
