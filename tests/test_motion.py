"""Motion descriptors on synthetic signals with known answers."""

import numpy as np
import pytest

from cmsweep.measures.motion import direction, direction_switches, lean, motion_type, rotation, straightness
from cmsweep.measures.order import run_patterns
from cmsweep.measures.order import angle_between

T = np.arange(310)


def swing(angle_deg, period=4.0, amp=0.1, n=310, offset=(0.0, 0.0)):
    s = amp * np.cos(2 * np.pi * np.arange(n) / period)
    a = np.radians(angle_deg)
    return np.stack([s * np.cos(a) + offset[0], s * np.sin(a) + offset[1]], axis=1)


@pytest.mark.parametrize("angle", [0.0, 30.0, 135.0, 170.0])
def test_direction_recovers_a_known_axis(angle):
    rng = np.random.default_rng(0)
    xy = swing(angle) + 0.005 * rng.normal(size=(310, 2))
    assert angle_between(direction(xy), angle) < 2.0
    assert straightness(xy) > 0.8


def test_rotation_and_circle():
    circle = 0.1 * np.stack([np.cos(2 * np.pi * T / 7), np.sin(2 * np.pi * T / 7)], axis=1)
    rate, same = rotation(circle)
    assert rate == pytest.approx(np.sin(2 * np.pi / 7), rel=1e-6) and same == 1.0
    assert rotation(circle[:, ::-1])[0] < 0                    # the other way round
    assert abs(rotation(swing(40))[0]) < 1e-9                  # a swing through the axis does not turn
    assert straightness(circle) < 0.05
    assert motion_type(circle) == "rotation"


def test_motion_types():
    rng = np.random.default_rng(1)
    assert motion_type(swing(30)) == "oscillation"
    assert motion_type(swing(30, amp=0.01, offset=(0.08, 0.02))) == "leaning"
    switching = np.concatenate([swing(30)[:200], swing(120)[200:]])
    assert direction_switches(switching) >= 1 and motion_type(switching, start=10) == "alternating"
    assert motion_type(0.1 * rng.normal(size=(310, 2))) == "aperiodic"
    assert motion_type(np.full((310, 2), 0.02) + 1e-5 * rng.normal(size=(310, 2))) == "still"
    assert lean(swing(30)) < 0.01


def test_a_diverged_window_is_not_called_still():
    xy = swing(30)
    xy[200:] = np.nan
    assert motion_type(xy) == "diverged"


def test_a_run_shorter_than_the_window_is_a_clear_error():
    from cmsweep.errors import InputError
    with pytest.raises(InputError, match="reads chaos steps 150 on; this run has 60"):
        motion_type(np.zeros((60, 2)))


def test_motion_type_judges_only_its_window():
    """A switch of direction at step 80 is outside steps 150.. : one steady oscillation there."""
    early_switch = np.concatenate([swing(10, period=3)[:80], swing(100, period=3)[80:]])
    assert direction_switches(early_switch) >= 1
    assert motion_type(early_switch) == "oscillation"
    assert motion_type(early_switch, start=10) == "alternating"


def test_a_change_of_period_alone_is_no_switch_of_direction():
    """The same axis with another period (or amplitude) is another pattern but not another direction."""
    faster = np.concatenate([swing(30, period=6)[:155], swing(30, period=3)[155:]])
    assert len(run_patterns(faster[None])[0]) >= 2                    # two patterns ...
    assert direction_switches(faster) == 0                             # ... one direction
    assert motion_type(faster, start=10) != "alternating"
    turning = np.concatenate([swing(30)[:155], swing(80)[155:]])     # 50 degrees apart
    assert direction_switches(turning) >= 1


def test_max_bend_from_the_global_variable_is_the_joints_bend(chosen_body):
    """max_bend_rad, from (x, y) alone, against the bend read off the upper link's orientation
    (MuJoCo C, every physics step of a Fig. 5 run, the instant each chaos step is recorded), and
    the 0.5 rad cone: the swing of Fig. 5 runs into its soft stop (from 0.35 rad) and stays within
    the cone (measured 0.389 rad at the chaos steps; 0.470 at the physics steps over 32 ICs,
    analysis/results/joint_limit)."""
    import numpy as np
    from cmsweep.engine import simulate
    from cmsweep.config.presets import PRESETS
    from cmsweep.measures.motion import bend_lever, max_bend
    from cmsweep.model.params import Setup

    e = PRESETS["fig5"]
    setup = Setup(e.model, e.rule, e.sensor, 40)
    g, bends = chosen_body.global_body_id, []

    def record(data, k):
        if k == chosen_body.substeps - 1:
            bends.append(np.arccos(np.clip(data.xmat[g][8], -1, 1)))

    run = simulate(chosen_body, setup, e.params(0, chosen_body.n_elements), "reference", on_substep=record)
    pivot, lever = bend_lever(chosen_body)
    assert lever == pytest.approx(0.369 / 2)
    assert max_bend(run.xy, pivot, lever) == pytest.approx(max(bends), abs=1e-9)
    assert 0.36 < max(bends) < 0.5
