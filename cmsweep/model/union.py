"""Union bodies: one MJCF holding the fibres of several bodies, so that one batch runs instances
of them all (mjcf/muscle_joint_union.toml: the muscle joint and its askew and disproportionate
variants, 12, 24 and 16 fibres of 28).

On a GPU a small batch's time is its physics steps run one after another, not its size, so the
three bodies' runs of a search generation take about the time of one body's as one call on the
union, where three calls take three times it. An instance of member body k on the union:
  - its model has the body field union.member = k (model.body_fields): the fibres its body lacks
    get peak force zero, so they pull on nothing, actively or passively;
  - its elements are its body's own, at the positions `Body.members[k's name]` of the union's
    element axis, in its body's ring order; the elements at the other positions stay at zero and
    drive only forceless fibres. Every chaos update (engine.loop.chaos_step) runs on the member's
    elements alone (`gather`, then `spread` back), so its ring, its mean field and its arithmetic
    are those of a run on its own body;
  - a merged Setup on the union (model.params.merged with union=...) gives each loop its member
    (Setup.members), and the instance's Params.loop picks its loop, hence its member.
The physics is the member body's up to rounding: the extra tendons are massless and forceless,
but MuJoCo sums the actuator forces over 28 fibres in the union's order.
"""

import dataclasses
import functools
import tomllib

import numpy as np

from cmsweep.errors import InputError
from cmsweep.model.body import description_folders


def union_of(model):
    """The union body whose description lists `model` among its [union] members (the first found
    in the description folders, by name), or None."""
    return _unions(description_folders()).get(model)


@functools.lru_cache(maxsize=None)
def _unions(folders):
    """member name -> union body name, from the descriptions' [union] tables (read, not compiled);
    a description in an earlier folder hides one of its name in a later folder, as in load_body."""
    out, seen = {}, set()
    for folder in folders:
        for path in sorted(folder.glob("*.toml")):
            if path.stem not in seen:
                seen.add(path.stem)
                for member in tomllib.loads(path.read_text()).get("union", {}).get("members", []):
                    out.setdefault(member, path.stem)
    return out


def gather(v, positions, xp):
    """The elements at `positions` of v's last axis (a member's own elements, in its ring order)."""
    return xp.take(v, positions, axis=-1)


def spread(v, positions, width, xp):
    """v (..., len(positions)) put back at `positions` of an element axis of `width`, zeros elsewhere."""
    back = np.full(width, len(positions))            # the zero column appended below
    back[positions] = np.arange(len(positions))
    zero = xp.zeros(v.shape[:-1] + (1,), v.dtype)
    return xp.take(xp.concatenate([v, zero], axis=-1), back, axis=-1)


def as_members(body, setup, plist):
    """The instances of a Setup on a union body with their member's body field (union.member of
    their loop's member) and their element states spread onto the union's elements; instances
    already so are kept. InputError where an instance's u0 fits neither its member nor the union,
    or it names another member."""
    names = list(body.members)
    out, spread_of = [], {}       # a generation's thousands of runs share a few ICs (model.params.initial_u)
    for p in plist:
        if not 0 <= p.loop < len(setup.members):
            raise InputError(f"an instance's loop {p.loop} is outside the setup's {len(setup.members)} members")
        member = setup.members[p.loop]
        k = names.index(member)
        if p.body.get("union.member", k) != k:
            raise InputError(f"an instance of loop {p.loop} ({member}) names union.member = {p.body['union.member']}")
        u0 = np.asarray(p.u0)
        at = body.members[member]
        if "union.member" in p.body and u0.shape[-1] == body.n_elements:
            out.append(p)               # a member already (evaluate's call_params, then simulate)
            continue
        if u0.shape[-1] == len(at):
            if (id(p.u0), member) not in spread_of:       # p.u0 lives as long as plist: its id is its own
                spread_of[id(p.u0), member] = spread(u0, at, body.n_elements, np)
            u0 = spread_of[id(p.u0), member]
        elif u0.shape[-1] != body.n_elements:
            raise InputError(f"an instance of {member} has {u0.shape[-1]} element states; expected {len(at)}")
        out.append(dataclasses.replace(p, u0=u0, body={**p.body, "union.member": float(k)}))
    return out


def member_trace(body, member, trace):
    """A trace on the union body as one of `member`'s: its elements' outputs only."""
    return dataclasses.replace(trace, u_out=gather(np.asarray(trace.u_out), body.members[member], np))


def check_members(body, setup):
    """InputError unless a Setup names members exactly when its body is a union of them."""
    loops = len(setup.variants) or 1
    if setup.members and (len(setup.members) != loops or not set(setup.members) <= set(body.members)):
        raise InputError(f"setup members {setup.members} are not one per loop among {body.name}'s "
                         f"{sorted(body.members) or 'none'}")
