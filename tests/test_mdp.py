"""Myopic MDP machinery, UCB / MVI rewards and the ``ucb`` / ``mvi`` policies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import ndtri

import channel_env
from agents import run_episode
from agents.mdp import MyopicMDP, state_graph, transition_probs, value_iteration
from agents.rewards import max_quantiles, mes_terms, mvi_reward, ucb_beta, ucb_reward
from channel_env.kinematics import MoveTable
from tests.test_lawnmower import run_decentralized, straight_scenario


# ----------------------------------------------------------------- transition model
def test_transition_probs_values():
    p = transition_probs([1, 1, 1])
    np.testing.assert_allclose(p[1], [0.091, 0.818, 0.091])
    np.testing.assert_allclose(p[0], [0.7, 0.2, 0.1])
    np.testing.assert_allclose(p[2], [0.1, 0.2, 0.7])
    p = transition_probs([1, 1, 0])
    np.testing.assert_allclose(p[0], [0.7 / 0.9, 0.2 / 0.9, 0.0])
    np.testing.assert_allclose(p[1], [0.091 / 0.909, 0.818 / 0.909, 0.0])
    assert not p[2].any()
    p = transition_probs([0, 1, 0], forced=True)
    np.testing.assert_array_equal(p, [[0, 0, 0], [0, 1, 0], [0, 0, 0]])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 9), st.integers(3, 9), st.floats(0.3, 1.0))
def test_transition_probs_sum_to_one(seed, rows, cols, density):
    rng = np.random.default_rng(seed)
    nav = rng.random((rows, cols)) < density
    moves = MoveTable(nav)
    child, probs = state_graph(moves)
    for _ in range(20):
        r, c, h = int(rng.integers(rows)), int(rng.integers(cols)), int(rng.integers(8))
        m = moves.mask[r, c, h]
        if not nav[r, c] or not m.any():
            continue
        p = transition_probs(m, bool(moves.forced[r, c, h]))
        s = (r * cols + c) * 8 + h
        np.testing.assert_allclose(probs[s], p)
        np.testing.assert_allclose(p.sum(axis=1)[m == 1], 1.0)
        assert not p[m == 0].any()                      # no illegal action
        assert not p[:, child[s] < 0].any()             # no mass on a missing child
        if moves.forced[r, c, h]:
            assert p[1, 1] == 1.0


# ----------------------------------------------------------------- value iteration
def _hand_tree():
    """Root 0 with children 1, 2, 3 (slots 0, 1, 2); state 2 goes on (forced) to leaf 4."""
    full = transition_probs([1, 1, 1])
    children = np.array([[1, 2, 3], [-1, -1, -1], [-1, 4, -1], [-1, -1, -1], [-1, -1, -1]])
    probs = np.zeros((5, 3, 3))
    probs[0] = full
    probs[2] = transition_probs([0, 1, 0], forced=True)
    reward = np.array([0.0, 10.0, 0.0, 5.0, 20.0])
    return reward, children, probs


def test_value_iteration_hand_tree():
    reward, children, probs = _hand_tree()
    u, sweeps = value_iteration(reward, children, probs, gamma=0.9, epsilon=0.1)
    u2 = 0.9 * 20.0
    q = [0.7 * 10 + 0.2 * u2 + 0.1 * 5, 0.091 * 10 + 0.818 * u2 + 0.091 * 5, 0.1 * 10 + 0.2 * u2 + 0.7 * 5]
    np.testing.assert_allclose(u, [0.9 * max(q), 10.0, u2, 5.0, 20.0])
    assert math.isclose(u[0], 0.9 * 16.089)
    assert sweeps == 4  # 3 to converge on a depth-2 tree, one more to see no change
    u1, s1 = value_iteration(reward, children, probs, max_sweeps=1)
    # one sweep from U = 0 gives U = R (and says it stopped after one)
    np.testing.assert_allclose(u1, reward)
    assert s1 == 1
    # marking state 2 a leaf cuts the look-ahead
    u3, _ = value_iteration(reward, children, probs, terminal=[0, 0, 1, 0, 0])
    assert math.isclose(u3[0], 0.9 * 7.5)


def test_value_iteration_stops_at_epsilon_on_a_cycle():
    children = np.array([[-1, 0, -1]])          # a state that loops onto itself
    probs = transition_probs([0, 1, 0], forced=True)[None]
    u, sweeps = value_iteration([1.0], children, probs, gamma=0.9, epsilon=0.1, max_sweeps=50)
    assert sweeps < 50 and abs(u[0] - 10.0) < 1.0
    u, sweeps = value_iteration([1.0], children, probs, gamma=0.9, epsilon=0.0, max_sweeps=50)
    assert sweeps == 50


def test_reachable_states_and_choice():
    nav = np.ones((12, 12), dtype=bool)
    moves = MoveTable(nav)
    mdp = MyopicMDP(moves, choose="utility")
    tree = mdp.tree(5, 5, 4)
    assert tree.states[0] == (5 * 12 + 5) * 8 + 4 and len(set(tree.states.tolist())) == len(tree.states)
    assert mdp.tree(5, 5, 4) is tree                   # cached
    rr, cc = np.divmod(tree.cells, 12)
    assert (np.abs(rr - 5) <= 6).all() and (np.abs(cc - 5) <= 6).all()
    reward = np.zeros((12, 12))
    reward[6, 5] = 5.0                                 # the child ahead
    reward[7:, :4] = 100.0                             # a rich area beyond the ahead-right (down-left) child
    assert mdp.plan(5, 5, 4, reward.ravel()) == 2      # utility looks ahead
    greedy = MyopicMDP(moves, choose="reward")
    assert greedy.plan(5, 5, 4, reward.ravel()) == 1   # the implementation: best child reward
    assert greedy.last_sweeps > 0                      # value iteration still ran
    with pytest.raises(ValueError):
        MyopicMDP(moves, choose="value")


def test_forced_turn_plan_is_legal():
    nav = np.ones((6, 6), dtype=bool)
    moves = MoveTable(nav)
    assert moves.forced[5, 2, 4]
    rng = np.random.default_rng(0)
    for choose in ("reward", "utility"):
        a = MyopicMDP(moves, choose=choose).plan(5, 2, 4, rng.random(36), rng)
        assert a == 1


# ----------------------------------------------------------------- rewards
def test_ucb_reward():
    assert math.isclose(ucb_beta(100, 3, 0.1), 2 * math.log(100 * 9 * math.pi ** 2 / 0.6))
    mean, var = np.array([10.0, 12.0, np.nan]), np.array([1e-3, 4e-4, 1.0])
    b = ucb_beta(2, 2)
    r = ucb_reward(mean, var, 2)
    np.testing.assert_allclose(r[:2], mean[:2] + b * var[:2] * 1e4)
    assert r[2] == -np.inf
    r = ucb_reward(mean, var, 2, form="textbook", var_scale=1.0)
    np.testing.assert_allclose(r[:2], mean[:2] + math.sqrt(b) * np.sqrt(var[:2]))
    with pytest.raises(ValueError):
        ucb_reward(mean, var, 1, form="paper")


def test_max_value_quantiles():
    q = max_quantiles([3.0], [2.0])
    np.testing.assert_allclose(q, 3.0 + 2.0 * ndtri([0.25, 0.5, 0.75]), atol=1e-6)
    n = 50  # iid: Pr[max <= z] = Psi(z)^n
    q = max_quantiles(np.zeros(n), np.ones(n))
    np.testing.assert_allclose(q, ndtri(np.array([0.25, 0.5, 0.75]) ** (1 / n)), atol=1e-6)


def test_mes_terms_safe_and_mvi_prefers_uncertainty():
    g = np.array([-60.0, -5.0, 0.0, 5.0, 60.0])
    v = mes_terms(g)
    assert np.isfinite(v).all() and (v >= -1e-12).all()
    assert v[0] > v[1] > v[2] > v[3] >= v[4]
    mean = np.array([10.0, 10.0, 10.0, 12.0, np.nan])
    var = np.array([1e-4, 4e-4, 1e-3, 1e-4, 1.0])
    for form in ("implementation", "textbook"):
        r = mvi_reward(mean, var, form=form)
        assert np.isfinite(r[:4]).all() and r[4] == -np.inf
        assert r[0] < r[1] < r[2]  # equal means: more uncertain, more information
    # extreme spreads (an unmeasured cell next to measured ones) stay finite
    r = mvi_reward(np.array([10.0, 23.0, 0.0]), np.array([1e-4, 1e-4, 1e4]))
    assert np.isfinite(r).all()
    r = mvi_reward(np.array([10.0, 20.0]), np.array([1e-6, 1e-6]), var_scale=1.0, form="textbook")
    assert np.isfinite(r).all()


# ----------------------------------------------------------------- policies
@pytest.mark.parametrize("policy", ["ucb", "mvi"])
@pytest.mark.parametrize("n", [1, 3])
def test_policy_finds_straight_channel(policy, n):
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=n, estimator="cell_kalman",
                                   max_time_s=8000.0)
    r = run_episode(env, policy, seed=0)
    assert r.found and r.valid and not r.timed_out


@pytest.mark.parametrize("policy,options", [("ucb", {"form": "textbook", "choose": "utility"}),
                                            ("mvi", {"form": "textbook", "choose": "utility", "n_samples": 10}),
                                            ("ucb", {"var_scale": 1.0, "delta": 0.5})])
def test_policy_options(policy, options):
    # Under actuation noise, with these options, the policy finds the channel fast: mean over seeds 1-3
    # 640-680 s here, while a random policy takes 1213 s (2120, 920, 600). The options must reach the
    # planner: the tracks differ from the defaults' on the same seed.
    def run(seed, **opts):
        env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=3, estimator="cell_kalman",
                                       max_time_s=8000.0, actuation_noise=True)
        return run_episode(env, policy, seed=seed, **opts)

    runs = [run(seed, **options) for seed in (1, 2, 3)]
    assert all(r.found and r.valid for r in runs)
    assert np.mean([r.mission_time_s for r in runs]) < 900.0
    assert run(1).tracks != runs[0].tracks
    with pytest.raises(TypeError, match="unknown_option"):
        run(1, unknown_option=1)


@pytest.mark.parametrize("policy", ["ucb", "mvi"])
def test_policy_through_proxy(policy):
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=3, estimator="cell_kalman",
                                   max_time_s=8000.0, illegal_action="raise")
    s = run_decentralized(env, policy, seed=2)
    assert s.found and s.valid


def test_the_reward_choice_without_value_iteration_makes_the_same_moves():
    """``run_vi=False`` (the policies' default) skips the reachable-state graph and the value iteration
    that ``choose="reward"`` ignores: the same move at every root, edges and forced turns included."""
    from agents.mdp_policy import UCBPolicy

    nav = channel_env.parallel_env(scenario="paper-1").bathymetry.navigable
    moves = MoveTable(nav)
    with_vi, without = MyopicMDP(moves, choose="reward"), MyopicMDP(moves, choose="reward", run_vi=False)
    rng = np.random.default_rng(4)
    roots = [(r, c, h) for r in range(nav.shape[0]) for c in range(nav.shape[1]) for h in range(8) if nav[r, c]]
    assert any(moves.forced[r, c, h] for r, c, h in roots)
    for k in rng.permutation(len(roots))[:600]:
        r, c, h = roots[k]
        reward = np.round(rng.random(nav.size) * 4) / 4          # ties too: both draw from the same rng state
        seed = int(rng.integers(1 << 30))
        a = with_vi.plan(r, c, h, reward, np.random.default_rng(seed))
        b = without.plan(r, c, h, reward, np.random.default_rng(seed))
        assert a == b, (r, c, h)
    assert with_vi.last_sweeps > 0 and without.last_sweeps == 0 and not without._trees
    assert UCBPolicy.__init__.__kwdefaults__["run_vi"] is False


def test_the_tree_cache_is_bounded_and_an_evicted_tree_plans_the_same(monkeypatch):
    """MyopicMDP keeps at most TREE_BYTES of look-ahead trees (the least recently used go first): a survey
    of a 100,000-cell map visits new poses all mission long. A tree built again plans the same action."""
    nav = np.ones((20, 20), dtype=bool)
    mdp = MyopicMDP(MoveTable(nav), choose="utility")
    reward = np.random.default_rng(1).random(400)
    first = mdp.plan(10, 10, 4, reward)
    one = mdp.tree(10, 10, 4).nbytes
    assert one > 0
    monkeypatch.setattr(MyopicMDP, "TREE_BYTES", 3 * one)
    for c in range(2, 18):
        mdp.plan(10, c, 2, reward)
    assert 1 <= len(mdp._trees) <= 4 and (10 * 20 + 10) * 8 + 4 not in mdp._trees
    assert mdp._tree_bytes == sum(t.nbytes for t in mdp._trees.values())
    assert mdp.plan(10, 10, 4, reward) == first
