"""Pursuit's two hypotheses (agents.pursuit, ``hypotheses``; agents.pursuit_belief.second_hypothesis and
hypothesis_groups): a second candidate apart from the first, the team split between them."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import POLICIES, make_team
from agents import pursuit_belief as pb
from tests.test_pursuit import geometry


def two_tops(second_seen=True):
    """P and measured: column 2 measured deep down to row 5, column 8 measured deep at its top (or not
    measured at all), everything else unmeasured at P = 0.5."""
    g = geometry(12, 11)
    p = np.full(g.shape, 0.5)
    measured = np.zeros(g.shape, dtype=bool)
    p[:6, 2], measured[:6, 2] = 0.99, True
    if second_seen:
        p[:2, 8], measured[:2, 8] = 0.99, True
    return g, p, measured


def test_second_hypothesis_needs_a_measured_deep_cell_of_its_own_outside_the_band():
    g, p, measured = two_tops()
    first = pb.candidate(p, g, 0.05)
    assert {c[1] for c in first[0][:6]} == {2}
    second = pb.second_hypothesis(p, measured, g, first, step_cost=0.05, band=2)
    assert second is not None
    ring = pb.band_mask(first[0], g.shape, 2)
    assert not any(ring[c] for c in second[0])           # apart from the first
    assert (0, 8) in second[0] and (1, 8) in second[0]   # through the second top
    # only an unmeasured detour: a hedge, not a hypothesis
    g, p, measured = two_tops(second_seen=False)
    assert pb.second_hypothesis(p, measured, g, pb.candidate(p, g, 0.05), step_cost=0.05, band=2) is None
    # a finite margin drops a second hypothesis that costs too much more than the first
    g, p, measured = two_tops()
    first = pb.candidate(p, g, 0.05)
    assert pb.second_hypothesis(p, measured, g, first, step_cost=0.05, band=2, margin=0.0) is None


def test_band_mask_is_the_chebyshev_neighbourhood():
    m = pb.band_mask([(5, 5)], (11, 11), 2)
    assert m.sum() == 25 and m[3, 3] and m[7, 7] and not m[2, 5] and not m[5, 8]
    assert pb.band_mask([(0, 0)], (4, 4), 0).sum() == 1


def test_groups_split_evenly_by_who_is_nearer_and_ignore_which_is_first():
    left = [(r, 2) for r in range(10)]
    right = [(r, 8) for r in range(10)]
    pos = {"a": (0, 1), "b": (0, 3), "c": (0, 7), "d": (0, 9)}
    g = pb.hypothesis_groups(pos, left, right)
    assert g == {"a": 0, "b": 0, "c": 1, "d": 1}
    assert pb.hypothesis_groups(pos, right, left) == {k: 1 - v for k, v in g.items()}  # same groups
    # three near the left: still two and two, the one relatively nearest the right goes right
    pos = {"a": (0, 1), "b": (0, 2), "c": (0, 4), "d": (0, 9)}
    assert pb.hypothesis_groups(pos, left, right) == {"a": 0, "b": 0, "c": 1, "d": 1}
    # an odd team: the larger share on the side more vehicles are nearer, whichever is called first
    pos = {"a": (0, 1), "b": (0, 2), "c": (0, 9)}
    assert pb.hypothesis_groups(pos, left, right) == {"a": 0, "b": 0, "c": 1}
    assert pb.hypothesis_groups(pos, right, left) == {"a": 1, "b": 1, "c": 0}
    assert pb.hypothesis_groups(pos, left, []) == {"a": 0, "b": 0, "c": 0}


def run_two_channels(n, **options):
    """Two straight channels (columns 2 and 12) whose tops the start edge sweep sees; the one at
    column 2 ends at row 14."""
    d = np.full((20, 15), 12.0)
    d[:15, 2] = 23.0
    d[:, 12] = 23.0
    env = channel_env.parallel_env(scenario=channel_env.Bathymetry(d, 20.0, name="decoy"), n_vehicles=n,
                                   estimator="cell_kalman", illegal_action="raise")
    u = env.unwrapped
    obs, infos = env.reset(seed=1)
    team = make_team(env, POLICIES["pursuit"], np.random.SeedSequence([1, 0x5EED]), **options)
    split = 0
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        groups = [p.group for p in team.policies.values() if p.hypothesis_path is not None]
        split += len(set(groups)) == 2
    assert u.episode_summary().valid and not u.mission.truncated
    return split, team


def test_four_vehicles_follow_both_channels_at_once():
    split, team = run_two_channels(4)
    assert split > 0
    assert all(p.illegal_fixes == 0 for p in team.policies.values())
    assert run_two_channels(4, hypotheses=1)[0] == 0      # v3: never
    assert run_two_channels(3)[0] == 0                    # "auto": only with four vehicles heard
    assert run_two_channels(3, hypotheses=2)[0] > 0


def test_hypothesis_options_are_checked():
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=1, estimator="cell_kalman")
    env.reset(seed=0)
    for key, bad in (("hypotheses", 3), ("hypotheses", True), ("hypotheses", "two"), ("hypothesis_band", -1),
                     ("hypothesis_band", 1.5), ("hypothesis_margin", -1.0)):
        with pytest.raises(ValueError, match=key):
            make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), **{key: bad})
