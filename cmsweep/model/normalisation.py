"""A sensor's normalisation constants, s_raw = (q - offset) / scale: the description's expressions
(a number, or "[factor *] quantity" of each element's actuator) resolved on a compiled model.
model.body resolves them for a body as described, model.instance_models again for an instance
whose body fields change the model."""

import numpy as np

from cmsweep.errors import BodyError


def actuator_quantity(model, act_id, name):
    lmin, lmax = model.actuator_lengthrange[act_id]
    values = {"lmin": lmin, "lmax": lmax, "lspan": lmax - lmin,
              "force": model.actuator_gainprm[act_id, 2]}
    if name not in values:
        raise BodyError(f"unknown quantity {name!r} in sensor normalisation; expected one of {sorted(values)}")
    return values[name]


def parse_constant(expr):
    """A normalisation constant of a description -> (factor, quantity name or None): a number,
    'name' (factor 1) or 'number * name'."""
    if isinstance(expr, (int, float)):
        return float(expr), None
    factor, _, name = expr.rpartition("*")
    return (float(factor) if factor.strip() else 1.0), name.strip()


def resolve_constant(model, act_ids, expr, factor=None):
    """A normalisation constant per element from `model`; factor, if given, replaces the
    expression's number (a sweep of body_fields' sensor.KIND.offset / .scale)."""
    own, name = parse_constant(expr)
    factor = own if factor is None else float(factor)
    if name is None:
        return np.full(len(act_ids), factor)
    return np.array([factor * actuator_quantity(model, i, name) for i in act_ids])
