"""measures/legs.py on signals of known kind: synchronised leg groups at known azimuths, paths
that turn away from a goal and back at known times, straight paths."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import logistic_series
from cmsweep.measures import legs, locomotion, table
from cmsweep.model.body import load_body

TC = 0.17
N = 12
AZ = np.radians(30.0 * np.arange(N))       # leg i at 30 i degrees, as mjcf/insect_legs.xml
GOAL = SimpleNamespace(xy=(-5.0, -5.0), radius=0.5)


def independent_legs(T, seed=0):
    """N uncoupled logistic orbits at a = 1.47 (two-band chaos): (T, N)."""
    x0 = np.random.default_rng(seed).uniform(0.05, 0.95, N)
    return np.stack([logistic_series(1.47, T, x0=x) for x in x0], axis=1)


def straight(T, angle_deg, speed=0.1):
    t = np.arange(T) * TC
    a = math.radians(angle_deg)
    return np.stack([speed * t * math.cos(a), speed * t * math.sin(a)], axis=-1)


def group_legs(T, members, others=None, noise=1e-3, seed=0):
    """u_out where `members` share one orbit (plus small independent noise) and the other legs
    run their own (others=None) or the mirror image of it about its mean (others='anti')."""
    rng = np.random.default_rng(seed)
    u = independent_legs(T, seed)
    s = u[:, members[0]].copy()
    for i in members:
        u[:, i] = s + noise * rng.normal(size=T)
    if others == "anti":
        for i in set(range(N)) - set(members):
            u[:, i] = 2 * s.mean() - s + noise * rng.normal(size=T)
    return u


def test_three_synchronised_legs_behind_a_straight_walk_are_the_hind_group():
    T = 200
    u = group_legs(T, [5, 6, 7])                                 # legs at 150, 180, 210 degrees
    xy = np.stack([straight(T, 0), straight(T, 180), straight(T, 90), np.zeros((T, 2)), straight(T, 0)])
    bad = np.array([False, False, False, False, True])
    out = legs.analyse_legs(xy, np.stack([u] * 5), TC, AZ, bad)
    assert set(out) == set(legs.COLUMNS)
    # walking +x: the group is right behind
    assert (out["sync_group_size"][0], out["n_hind_sync"][0], out["hind_share"][0]) == (3, 3, 1.0)
    assert out["sync_azimuth_deg"][0] == pytest.approx(180.0, abs=1e-6)
    # walking -x: the same legs lead
    assert (out["sync_group_size"][1], out["n_hind_sync"][1], out["hind_share"][1]) == (3, 0, 0.0)
    assert out["sync_azimuth_deg"][1] == pytest.approx(0.0, abs=1e-6)
    # walking +y: the hind half is 210..330 degrees; of the group only leg 7 (210) is in it
    assert (out["n_hind_sync"][2], out["hind_share"][2]) == (1, pytest.approx(1 / 3))
    assert out["sync_azimuth_deg"][2] == pytest.approx(90.0, abs=1e-6)
    # no motion (no direction of travel) and a diverged run: NaN
    for k in ("sync_group_size", "n_hind_sync", "hind_share", "sync_azimuth_deg"):
        assert np.isnan(out[k][3]) and np.isnan(out[k][4])
    assert np.isnan(out["n_leg_roles"][4]) and out["n_leg_roles"][3] == 10     # the group + 9 lone legs


def test_the_torso_yaw_turns_the_hind_half_with_the_body():
    T = 200
    u = group_legs(T, [5, 6, 7])
    xy = np.stack([straight(T, 90), straight(T, 0), straight(T, 0)])
    yaw = np.stack([np.full(T, math.pi / 2), np.full(T, math.pi / 2), 0.5 * np.arange(T)])
    out = legs.analyse_legs(xy, np.stack([u] * 3), TC, AZ, np.zeros(3, bool), yaw=yaw)
    # torso turned +90 degrees walking +y: in the torso frame it walks +x, legs 5-7 behind
    assert (out["n_hind_sync"][0], out["hind_share"][0]) == (3, 1.0)
    # turned +90 walking +x: in the torso frame it walks -y, the hind half is 30..150 degrees
    assert (out["n_hind_sync"][1], out["sync_azimuth_deg"][1]) == (1, pytest.approx(90.0, abs=1e-6))
    # a torso spinning under its path: no steady direction of travel in its frame
    assert np.isnan(out["n_hind_sync"][2])
    # without yaw the +y walk of row 0 is judged in the world frame (the stated assumption)
    plain = legs.analyse_legs(xy[:1], u[None], TC, AZ, np.zeros(1, bool))
    assert plain["n_hind_sync"][0] == 1


def test_fig14_like_anti_phase_groups_pick_the_group_behind():
    T = 200
    rows = [group_legs(T, [5, 6, 7, 8], "anti"), group_legs(T, [5, 6, 7], "anti")]
    xy = np.stack([straight(T, 15)] * 2)                         # behind = 195 degrees
    out = legs.analyse_legs(xy, np.stack(rows), TC, AZ, np.zeros(2, bool))
    # hind half (105, 285): legs 4..9. Four legs 150-240 all in it, the other group only 2
    assert (out["sync_group_size"][0], out["n_hind_sync"][0], out["hind_share"][0]) == (4, 4, 1.0)
    assert out["sync_azimuth_deg"][0] == pytest.approx(180.0, abs=1e-6)
    # three legs 150-210 tie with the 9-leg group's flank legs 4, 8, 9 at 3 hind legs each: the
    # group that points backward wins, not the larger one
    assert (out["sync_group_size"][1], out["n_hind_sync"][1], out["hind_share"][1]) == (3, 3, 1.0)
    assert out["n_leg_roles"].tolist() == [2, 2]
    assert out["role_spread"] == pytest.approx([2.0, 2.0], abs=0.01)


def test_band_chaos_of_uncoupled_legs_is_not_synchronisation():
    """Two-band orbits correlate at |r| ~ 0.86 with nothing coupling them: locomotion's 0.9 links
    some of them, SYNC_CORR keeps them apart."""
    T = 200
    u = independent_legs(T, seed=3)
    r = np.abs(np.corrcoef(u[-legs.LATE_STEPS:].T)[np.triu_indices(N, 1)])
    assert r.min() > 0.75 and locomotion.SYNC_CORR < r.max() < legs.SYNC_CORR
    out = legs.analyse_legs(straight(T, 0)[None], u[None], TC, AZ, np.zeros(1, bool))
    assert out["sync_group_size"][0] == 0 and out["n_hind_sync"][0] == 0 and np.isnan(out["hind_share"][0])
    assert out["n_leg_roles"][0] == N and out["role_spread"][0] == 0.0


def test_roles_by_phase_and_amplitude():
    T = 200
    s = independent_legs(T)[:, 0]
    v = s - s[-legs.LATE_STEPS:].mean()
    same = np.tile(s[:, None], (1, N))
    anti = np.where(np.isin(np.arange(N), [2, 3, 4, 5]), 0.1 + v[:, None], 0.1 - v[:, None])
    amp = 0.1 + v[:, None] * np.where(np.arange(N) < 6, 1.0, 0.3)
    near = 0.1 + v[:, None] * np.where(np.arange(N) % 2, 1.0, 1.1)     # 10 % apart: one role
    still = np.full((T, N), 0.3)
    u = np.stack([same, anti, amp, near, still])
    out = legs.analyse_legs(np.stack([straight(T, 0)] * 5), u, TC, AZ, np.zeros(5, bool))
    assert out["n_leg_roles"].tolist() == [1, 2, 2, 1, 1]
    scale = math.sqrt((1 + 0.09) / 2)
    assert out["role_spread"] == pytest.approx([0.0, 2.0, 0.7 / scale, 0.0, 0.0], abs=1e-6)
    # a gradual spread of amplitudes 0.5..1.5 (neighbours 0.09 apart) does not chain into one
    # role: every pair of a role must be alike
    ramp = 0.1 + v[:, None] * np.linspace(0.5, 1.5, N)
    # the same motion about two different levels (one standard deviation apart): two roles
    level = 0.1 + v[:, None] + np.where(np.arange(N) < 6, 0.0, v[-legs.LATE_STEPS:].std())
    more = legs.analyse_legs(np.stack([straight(T, 0)] * 2), np.stack([ramp, level]), TC, AZ, np.zeros(2, bool))
    assert 3 <= more["n_leg_roles"][0] <= 6 and more["n_leg_roles"][1] == 2
    assert more["role_spread"][1] == pytest.approx(1.0, abs=1e-6)
    # in-phase legs of different amplitude are one synchronised group (correlation 1)...
    assert out["sync_group_size"][2] == 12
    # ...and the all-round group has no direction; walking +x 5 of its legs are behind (legs 3
    # and 9, at +-90 degrees, on neither half)
    assert out["hind_share"][2] == 5 / 12 and np.isnan(out["sync_azimuth_deg"][2])


def test_batched_equals_one_at_a_time():
    T = 150
    u = np.stack([group_legs(T, [5, 6, 7], seed=1), group_legs(T, [0, 1, 2, 3], "anti", seed=2),
                  independent_legs(T, 4)])
    xy = np.stack([straight(T, 10), straight(T, 200), straight(T, 300)])
    batch = legs.analyse_legs(xy, u, TC, AZ, np.zeros(3, bool))
    for i in range(3):
        one = legs.analyse_legs(xy[i:i + 1], u[i:i + 1], TC, AZ, np.zeros(1, bool))
        for k in legs.COLUMNS:
            np.testing.assert_array_equal(batch[k][i:i + 1], one[k])


def path(*segments, T):
    """xy (T, 2) from (seconds, direction in degrees or None for standing, speed) segments from
    (0, 0), padded by standing still."""
    v = []
    for secs, deg, speed in segments:
        n = int(round(secs / TC))
        d = np.zeros(2) if deg is None else speed * TC * np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
        v += [d] * n
    v = np.array(v[:T - 1] + [np.zeros(2)] * max(0, T - 1 - len(v)))
    return np.concatenate([np.zeros((1, 2)), np.cumsum(v, axis=0)])


def test_heading_losses_and_recoveries_at_known_times():
    T = 480
    to = 225.0                                              # the goal (-5, -5) from the start
    xy = np.stack([
        path((20, to, 0.1), (6, 0, 0.1), (20, to, 0.1), T=T),            # 0: 6 s away (135 deg off), back
        path((20, to, 0.1), (60, 0, 0.1), T=T),                           # 1: away for good
        path((40, to, 0.1), T=T),                                         # 2: straight
        path((20, to, 0.1), (1.2, 45, 0.1), (20, to, 0.1), T=T),          # 3: a 1.2 s reversal
        path((80, to, 0.1), (10, 0, 0.1), T=T),                           # 4: reaches the goal, then leaves
        path((10, 45, 0.1), (30, to, 0.1), T=T),                          # 5: starts away, then finds it
        path((20, to, 0.1), (5, None, 0), (20, to, 0.1), T=T),            # 6: stalls 5 s on the way
        np.zeros((T, 2)),                                                 # 7: never moves
        path((40, to, 0.1), T=T),                                         # 8: diverged (NaN below)
        path((20, to, 0.1), (6, 0, 0.1), (15, to, 0.1), (4, 90, 0.1), (20, to, 0.1), T=T),   # 9: two losses
    ])
    xy[8, 300:] = np.nan
    out = legs.analyse_heading(GOAL, xy, TC)
    assert set(out) == set(legs.GOAL_COLUMNS)
    n, rec, mean, acq = out["n_heading_losses"], out["recovered"], out["mean_recovery_s"], out["goal_acquired_s"]
    assert n.tolist()[:7] == [1, 1, 0, 0, 0, 0, 0] and n[9] == 2
    assert rec.tolist() == [True, False, True, True, True, True, True, False, False, True]
    # the recovery takes the 6 s spent going away, give or take the 2 s span's smoothing
    assert mean[0] == pytest.approx(6.0, abs=0.5)
    assert mean[9] == pytest.approx((6.0 + 4.0) / 2, abs=0.5)
    assert np.isnan(mean[1]) and np.isnan(mean[2])
    # how far off it got: going +x from (-1.41, -1.41) to (-0.81, -1.41) the goal lies at 220.6
    # degrees at the end, 139.4 from +x (138.7 at the last span centred on the away segment);
    # 0 straight, nothing after the goal. The 1.2 s reversal: the 2 s spans over it move back and
    # forth, net < MIN_SPEED, so it reads as a stall, not a turn
    worst = out["max_heading_error_deg"]
    end = 360 - np.degrees(np.arctan2(-5 + 1.414, -5 + 0.814)) % 360
    assert worst[0] == pytest.approx(end, abs=1.0) and worst[3] < 45.0
    assert worst[2] < 1e-6 and worst[4] < 1e-6 and worst[6] < 1e-6 and np.isnan(worst[7])
    # acquired as soon as the first centred span walks toward the goal (step H), or after the
    # 10 s start away from it
    assert acq[0] == pytest.approx((legs.HEADING_SPAN // 2 + 1) * TC)
    assert acq[5] == pytest.approx(10.0, abs=1.5)
    for k in ("goal_acquired_s", "n_heading_losses", "mean_recovery_s", "max_heading_error_deg"):
        assert np.isnan(out[k][7]) and np.isnan(out[k][8])
    # the same turn away (135 degrees off) held only 1.5 s: above 90 degrees while moving, but for
    # less than LOSS_MIN_S: no loss
    brief = legs.analyse_heading(GOAL, path((20, to, 0.1), (1.5, 0, 0.1), (20, to, 0.1), T=T)[None], TC)
    assert brief["max_heading_error_deg"][0] > legs.LOSS_DEG
    assert brief["n_heading_losses"][0] == 0 and brief["recovered"][0]


def test_loss_time_brackets_the_turn():
    """The error crosses 90 degrees within a few steps of the turn (the span is centred)."""
    T = 300
    xy = path((20, 225, 0.1), (60, 0, 0.1), T=T)[None]
    err, moving = legs.heading_error(GOAL, xy, TC)
    turn = int(round(20 / TC))
    first = np.argmax(err[0] > legs.LOSS_DEG)
    assert moving[0, legs.HEADING_SPAN // 2: T - legs.HEADING_SPAN // 2].all()
    assert turn <= first <= turn + legs.HEADING_SPAN // 2


def test_leg_azimuth_of_the_insect_bodies():
    insect, goal = load_body("insect"), load_body("insect_goal")
    np.testing.assert_allclose(np.degrees(legs.leg_azimuth(insect)) % 360, 30.0 * np.arange(N), atol=1e-3)
    np.testing.assert_allclose(legs.leg_azimuth(goal), goal.goal.leg_azimuth)


def test_columns_do_not_clash_and_the_onset_is_locomotions():
    names = legs.COLUMNS + legs.GOAL_COLUMNS
    assert len(set(names)) == len(names)
    assert not set(names) & set(table.COLUMNS + locomotion.COLUMNS + locomotion.GOAL_COLUMNS)
    assert "locomotion_onset_s" in locomotion.COLUMNS      # the time to steady locomotion, reused


def test_phase_groups_of_two_band_legs():
    """Legs alternating between two bands, each in the phase given: all in one phase (a hopper),
    a 9:3 split whose three adjacent legs kick together, and 6:6 with every other leg opposite."""
    T = 200
    t = np.arange(T)[:, None]

    def bands(phase):                                  # phase (N,) of +-1: high on even or odd steps
        return 0.5 + 0.3 * phase[None, :] * np.where(t % 2 == 0, 1.0, -1.0)

    one = np.ones(12)
    nine_three = np.where(np.arange(12) < 3, -1.0, 1.0)
    six_six = np.where(np.arange(12) % 2 == 0, -1.0, 1.0)
    u = np.stack([bands(one), bands(nine_three), bands(six_six)])
    out = legs.analyse_legs(np.stack([straight(T, 0)] * 3), u, TC, AZ, np.zeros(3, bool))
    assert out["phase_majority"].tolist() == [12, 9, 6]
    assert np.isnan(out["phase_minority_arc"][0]) and out["phase_minority_arc"][1:].tolist() == [1.0, 0.0]
    rising, minority = legs.phase_split(bands(nine_three))
    assert minority.sum() == 3 and legs.one_arc(np.roll(minority, 10)) and not legs.one_arc(six_six > 0)
