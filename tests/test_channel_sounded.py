"""The channel test's sounded rule (``channel_sounded``) and the exact GP's grid-relative kernel.

``random:1000`` has 5 m cells: with the authors' kernel in metres the GP carried deep readings into
shallow cells and both PBACS and pursuit declared channels that are not valid."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import run_episode
from channel_env.onboard import MapGeometry
from channel_env.onboard.autonomy import passable_cells
from channel_env.onboard.estimators.exact_gp import ExactGP, grid_relative_ks

SEED = 306565002          # the benchmark's seed of random:1000, run 0


def test_passable_cells_need_a_sounding_when_given():
    mean = np.array([[25.0, 25.0, 25.0]])
    nav = np.ones((1, 3), bool)
    snd = np.array([[True, False, True]])
    assert passable_cells(mean, np.zeros((1, 3)), nav, 20.0).tolist() == [[True, True, True]]
    assert passable_cells(mean, np.zeros((1, 3)), nav, 20.0, sounded=snd).tolist() == [[True, False, True]]


def test_channel_sounded_must_be_a_bool():
    with pytest.raises(ValueError, match="channel_sounded"):
        channel_env.parallel_env(scenario="test-straight", n_vehicles=1, channel_sounded="yes")


def test_grid_relative_kernel():
    assert grid_relative_ks(20.0) == pytest.approx(0.005)
    assert grid_relative_ks(5.0) == pytest.approx(0.08)
    nav = np.ones((4, 3), bool)
    start, goal = np.zeros_like(nav), np.zeros_like(nav)
    start[0], goal[-1] = True, True
    geo = MapGeometry((4, 3), 5.0, nav, start, goal, 20.0)
    assert ExactGP(geo).ks == pytest.approx(0.08)
    assert ExactGP(geo, ks=0.005).ks == 0.005
    assert ExactGP(geo, length_m=10.0).ks == pytest.approx(0.005)


def _sounded_by_someone(env, channel):
    u = env.unwrapped
    count = sum(np.asarray(u.onboard(a).sample_count) for a in u.possible_agents)
    return all(count[r, c] > 0 for r, c in channel)


@pytest.mark.parametrize("policy", ["pursuit", "pbacs"])
def test_a_5_m_map_gives_a_valid_channel_by_default(policy):
    env = channel_env.parallel_env(scenario="random:1000", n_vehicles=3)
    e = run_episode(env, policy, seed=SEED)
    assert e.found and e.valid
    assert _sounded_by_someone(env, e.channel)


def test_the_authors_metre_kernel_and_belief_only_rule_declare_a_false_channel_there():
    env = channel_env.parallel_env(scenario="random:1000", n_vehicles=3, channel_sounded=False,
                                   estimator_options={"ks": 0.005})
    e = run_episode(env, "pursuit", seed=SEED)
    assert e.found and not e.valid
    assert not _sounded_by_someone(env, e.channel)


def test_teammates_soundings_mark_cells_sounded_with_shared_soundings():
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman")
    e = run_episode(env, "lawnmower", seed=0, max_steps=40)
    u = env.unwrapped
    a, b = (u.onboard(n) for n in u.possible_agents)
    snd, own, other = np.asarray(a.sounded), np.asarray(a.sample_count) > 0, np.asarray(b.sample_count) > 0
    assert e.steps == 40 and a.version > 0
    assert (own & ~other).any() and (other & ~own).any()
    assert (snd & other & ~own).any()                           # teammates' cells were heard
    assert not (snd & ~own & ~other).any()                      # and nothing nobody sounded
