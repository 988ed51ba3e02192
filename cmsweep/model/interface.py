"""The gain/offset interface between chaos elements and the body, eqs (7)-(10).

    u_out = g_u    u     + o_u        (7)   element state -> element output
    m     = g_uout u_out + o_uout     (8)   output -> motor command (muscle activation, torque)
    s_in  = g_sin  s_raw + o_sin      (9)   raw sensor -> sensor input
    s     = g_s    s_in  + o_s        (10)  sensor input -> value fed to the update rule

with, for the tension sensor, s_in clipped to [-1, 1] before (10) (footnote 3).
The functions use only arithmetic and `.clip`, so they run unchanged on JAX arrays (the batched
rollout) and on NumPy float64 arrays (the exact path).
"""

import dataclasses

import jax


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Gains:
    """The eight constants of eqs (7)-(10); the same for every element (section 3)."""

    g_u: float
    o_u: float
    g_uout: float
    o_uout: float
    g_sin: float
    o_sin: float
    g_s: float
    o_s: float


GAIN_NAMES = tuple(f.name for f in dataclasses.fields(Gains))


def element_output(u, g):
    """u_out, eq. (7): what the cluster plots of Figs 3-6 show."""
    return g.g_u * u + g.o_u


def motor_command(u, g):
    """m, eqs (7)-(8). Saturation to the actuator's control range is the body's business."""
    return g.g_uout * element_output(u, g) + g.o_uout


def sensor_value(s_raw, g, clamp_s_in):
    """s, eqs (9)-(10); clamp_s_in applies footnote 3 (a Python bool: it selects code)."""
    s_in = g.g_sin * s_raw + g.o_sin
    if clamp_s_in:
        s_in = s_in.clip(-1.0, 1.0)
    return g.g_s * s_in + g.o_s
