"""The paper's experiments as named presets: rule, sensor, a, eps and the interface gains, taken
from section 3.1.1, the figure captions and Table 3.

A preset is plain data; the CLI and the sweep specs start from one and override fields.
"""

import dataclasses

from cmsweep.errors import InputError
from cmsweep.model.body import load_body
from cmsweep.model.interface import Gains
from cmsweep.model.params import make_params

# Section 3.1.1: (g_uout, o_uout) = (0.5, 0.5) in all muscle-joint experiments; (g_sin, o_sin) is
# (-2.5, 3.0) for the tension sensor and (1.0, 0.0) for the length sensor.
MUSCLE_MOTOR = dict(g_uout=0.5, o_uout=0.5)
MUSCLE_SENSOR = {"tension": dict(g_sin=-2.5, o_sin=3.0), "length": dict(g_sin=1.0, o_sin=0.0)}


@dataclasses.dataclass(frozen=True)
class Experiment:
    model: str
    rule: str
    sensor: str
    a: float
    eps1: float
    eps2: float
    gains: Gains
    caption: str

    def params(self, seed, n_elements):
        """The Params of initial condition `seed` for a body of n_elements elements."""
        return make_params(self.a, self.eps1, self.eps2, self.gains, seed, n_elements)


def _muscle(rule, sensor, a, eps, g_u, o_u, g_s, o_s, caption):
    gains = Gains(g_u=g_u, o_u=o_u, g_s=g_s, o_s=o_s, **MUSCLE_MOTOR, **MUSCLE_SENSOR[sensor])
    return Experiment("muscle_joint", rule, sensor, a, eps, eps, gains, caption)


# Tension-sensor gains of Figs 3, 4, 7, 10: g_u = 1.7, g_s = 2.0, o_u = -0.65, o_s = -1.0.
_T = dict(g_u=1.7, o_u=-0.65, g_s=2.0, o_s=-1.0)

PRESETS = {
    # Fig. 3: no sensor feedback (Type-A, eps1 = eps2 = 0); the gains are those of Fig. 4.
    "fig3": _muscle("A", "tension", 1.6, 0.0, **_T, caption="no sensor feedback"),
    "fig4": _muscle("A", "tension", 1.55, 0.3, **_T, caption="tension feedback, Type-A"),
    "fig5": _muscle("B", "length", 1.6, 0.0, g_u=1.7, o_u=-0.65, g_s=1.0, o_s=0.0,
                    caption="length feedback, Type-B"),
    # Fig. 6 gives no eps; Type-A without eps would be Fig. 3, so eps = 0.3 as in Figs 4 and 10.
    "fig6": _muscle("A", "length", 1.6, 0.3, g_u=0.52, o_u=-0.107, g_s=1.0, o_s=0.0,
                    caption="length feedback, Type-A: switching direction"),
    "fig7": _muscle("A", "tension", 1.55, 0.3, **_T, caption="the (a, eps) map"),
    "fig9": _muscle("B", "length", 1.6, 0.0, g_u=0.52, o_u=-0.107, g_s=1.0, o_s=0.0,
                    caption="askew fibres, Type-B"),
    "fig10": _muscle("A", "tension", 1.55, 0.3, **_T, caption="disproportionate fibres"),
    "fig12": _muscle("B", "length", 1.6, 0.0, g_u=0.82, o_u=-0.3, g_s=1.0, o_s=0.0,
                     caption="obstacle, Type-B"),
}

# The insect robot, Table 3: (g_uout, o_uout) = (1, 0), (g_sin, o_sin) = (1.25, 0), (g_s, o_s) =
# (0.5, 0.5) in every experiment; (g_u, o_u) = (0.4, -0.28) from the captions of Figs 14 and 16.
INSECT_GAINS = Gains(g_u=0.4, o_u=-0.28, g_uout=1.0, o_uout=0.0, g_sin=1.25, o_sin=0.0, g_s=0.5, o_s=0.5)
PRESETS |= {
    # 3.2.2 "with no sensor feedback": u <- f(u) (Type-A, eps = 0) at Fig. 14's a and gains
    "insect_nofb": Experiment("insect", "A", "angle", 1.47, 0.0, 0.0, INSECT_GAINS,
                              "insect, no sensor feedback"),
    "fig14": Experiment("insect", "C", "angle", 1.47, 0.1, 0.1, INSECT_GAINS, "insect, sensor feedback, Type-C"),
    "fig16": Experiment("insect_goal", "C", "angle", 1.6, 0.3, 0.3, INSECT_GAINS,
                        "goal-directed insect, Type-C"),
}


def default_gains(model, sensor):
    """Gains used when only (model, rule, sensor) are given: the body description's [gains.SENSOR]
    (the muscle joint's are the Fig. 4 tension and Fig. 5 length gains, the insect's Table 3's)."""
    gains = load_body(model).gains.get(sensor)
    if gains is None:
        raise InputError(f"model {model} gives no gains for its {sensor} sensor: add [gains.{sensor}] to its "
                         f"description or start from a preset (--preset)")
    return gains
