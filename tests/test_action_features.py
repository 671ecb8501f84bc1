"""channel_search_v1: the per-action block of the observation (channel_env.action_features) and its layout."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from channel_env.action_features import N_CONTEXT, N_FEATURES, ActionFeatures, block_size
from channel_env.kinematics import make_moves
from channel_env.observation import observation_size, split_observation
from tests.conftest import make_env, straight_map


def _geometry():
    env = make_env(straight_map(15, 10, channel=(4,)), n_vehicles=1)
    env.reset(seed=0)
    return env.unwrapped.mission.geometry


def _view(geo, *, deep_rows=range(0, 6), version=1):
    """A belief that measured column 4 deep on ``deep_rows`` and knows nothing else."""
    rows, cols = geo.shape
    mean = np.zeros((rows, cols))
    var = np.ones((rows, cols))
    sounded = np.zeros((rows, cols), dtype=bool)
    for r in deep_rows:
        mean[r, 4] = geo.threshold_ft + 8.0
        var[r, 4] = 0.01
        sounded[r, 4] = True
    return SimpleNamespace(name="usv_0", version=version, mean=mean, var=var, sounded=sounded)


def _rows(block):
    return block[:3 * N_FEATURES].reshape(3, N_FEATURES), block[3 * N_FEATURES:]


def test_moves_toward_the_candidate_cost_least_and_its_cells_are_flagged():
    geo = _geometry()
    moves = make_moves(geo.navigable)
    af = ActionFeatures(geo)
    view = _view(geo)
    # at (6, 2) heading down (4): ahead-left is down-right (heading 3, toward column 4), ahead-right down-left
    rows, ctx = _rows(af.build(view, moves, 6, 2, 4, 100.0, []))
    assert list(rows[:, 0]) == [1.0, 1.0, 1.0]
    assert rows[0, 6] == 0.0 and rows[2, 6] > 1.0        # excess route to the nearest open candidate cell
    assert rows[0, 5] < rows[1, 5] < rows[2, 5]
    assert (rows[0, 12], rows[0, 13]) == (1.0, 1.0) and (rows[2, 12], rows[2, 13]) == (1.0, -1.0)
    assert ctx[0] == 1.0 and ctx[1] > 0
    # one cell beside the channel: ahead-left lands on (7, 4), an open cell of the candidate
    rows, _ = _rows(af.build(view, moves, 6, 3, 4, 110.0, []))
    assert rows[0, 3] == 1.0 and rows[0, 4] == 1.0 and rows[0, 2] == 0.0 and rows[0, 1] > 0.5
    assert rows[2, 3] == 0.0 and rows[2, 1] < rows[0, 1]
    # a measured deep cell of the candidate is on it but not open
    rows, _ = _rows(af.build(view, moves, 3, 3, 4, 120.0, []))
    assert rows[0, 3] == 1.0 and rows[0, 4] == 0.0 and rows[0, 2] == 1.0


def test_visited_cells_are_not_open_and_a_nearer_teammate_takes_its_share():
    geo = _geometry()
    moves = make_moves(geo.navigable)
    af = ActionFeatures(geo)
    view = _view(geo)
    # a teammate reported at (7, 4): that cell awaits the next map epoch, so it is not open any more
    rows, ctx = _rows(af.build(view, moves, 6, 3, 4, 100.0, [(7, 4)]))
    assert rows[0, 3] == 1.0 and rows[0, 4] == 0.0
    assert rows[0, 11] == 0.0                             # the target is the teammate's cell
    # cells nearer the teammate than this vehicle are the teammate's: "mine" costs more than "open"
    assert ctx[2] < ctx[1] and rows[1, 7] > rows[1, 5]
    # 120 s later the visit no longer holds the cell back (pursuit's pending_s)
    rows, _ = _rows(af.build(view, moves, 6, 3, 4, 300.0, []))
    assert rows[0, 4] == 1.0


def test_not_deciding_gives_zeros_and_illegal_moves_are_zero():
    geo = _geometry()
    moves = make_moves(geo.navigable)
    af = ActionFeatures(geo)
    view = _view(geo)
    assert not af.build(view, moves, 6, 2, 4, 0.0, [], deciding=False).any()
    # on the left edge heading down: ahead-right (down-left) leaves the grid
    rows, _ = _rows(af.build(view, moves, 6, 0, 4, 0.0, []))
    assert rows[2].tolist() == [0.0] * N_FEATURES and rows[0, 0] == 1.0


def test_v1_layout_in_the_env_and_v0_reachable():
    env1 = make_env(n_vehicles=2)
    env0 = make_env(n_vehicles=2, observation="v0")
    n0 = observation_size(11, 16)
    assert env0.observation_space("usv_0")["observation"].shape == (n0,) == (2652,)
    assert env1.observation_space("usv_0")["observation"].shape == (n0 + block_size(3),) == (2704,)
    o1, _ = env1.reset(seed=3)
    o0, _ = env0.reset(seed=3)
    for _ in range(12):
        for a in o1:
            assert env1.observation_space(a).contains(o1[a])
            np.testing.assert_array_equal(o1[a]["observation"][:n0], o0[a]["observation"])   # the same missions
            parts = split_observation(o1[a]["observation"], env1.unwrapped.config)
            assert parts["actions"].shape == (3, N_FEATURES) and parts["context"].shape == (N_CONTEXT,)
            deciding = bool(parts["vector"][12])
            if deciding:
                np.testing.assert_array_equal(parts["actions"][:, 0], o1[a]["action_mask"])
            else:
                assert not parts["actions"].any()
        acts = {a: int(np.flatnonzero(o1[a]["action_mask"])[-1]) for a in env1.agents}
        o1, *_ = env1.step(acts)
        o0, *_ = env0.step(acts)
    assert env1.metadata["name"] == "channel_search_v1"


def test_waypoint_moves_get_eight_rows_and_a_mixed_team_its_own_sizes():
    env = make_env(n_vehicles=2, move_model="waypoint")
    obs, _ = env.reset(seed=0)
    parts = split_observation(obs["usv_0"]["observation"], env.unwrapped.config)
    assert parts["actions"].shape == (8, N_FEATURES)
    env = make_env(n_vehicles=2, move_model=["heading", "waypoint"])
    obs, _ = env.reset(seed=0)
    n0 = observation_size(11, 16)
    assert [obs[a]["observation"].size for a in ("usv_0", "usv_1")] == [n0 + block_size(3), n0 + block_size(8)]
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)
    state = env.state()
    assert state.shape == (2, n0 + block_size(8)) and not state[0, n0 + block_size(3):].any()
    np.testing.assert_array_equal(state[1], obs["usv_1"]["observation"])
    with pytest.raises(ValueError, match="observation"):
        make_env(n_vehicles=2, observation="v2")
