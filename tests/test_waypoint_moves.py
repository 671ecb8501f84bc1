"""Waypoint moves (config ``move_model``): the table, the env's spaces and timing, scripted policies on it."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import channel_env
from agents import run_episode
from channel_env.coverage import lawnmower_time_s
from channel_env.kinematics import MoveTable, WaypointMoveTable, make_moves
from tests.conftest import make_env, random_actions, simulator, straight_map


def test_table_legal_moves_and_turn_times():
    nav = np.ones((5, 6), bool)
    nav[2, 3] = False
    t = WaypointMoveTable(nav, turn_rate_dps=45.0, cell_time_s=8.0)
    # any navigable neighbour, whatever the heading; the blocked cell (2, 3) is east of (2, 2)
    for h in range(8):
        assert t.mask[2, 2, h].tolist() == [1, 1, 0, 1, 1, 1, 1, 1]
        assert t.mask[0, 0, h].tolist() == [0, 0, 1, 1, 1, 0, 0, 0]  # a corner: east, south-east, south
    assert not t.forced.any()
    # 45 deg/s: 1 s per 45 degrees, the shorter way round; 180 degrees = 4 s
    assert t.turn_s[4, 4] == 0 and t.turn_s[4, 2] == 2.0 and t.turn_s[4, 6] == 2.0 and t.turn_s[4, 0] == 4.0
    assert t.turn_s[0, 7] == 1.0 and np.allclose(t.turn_cells, t.turn_s / 8.0)
    assert t.apply(2, 2, 0, 4) == (3, 2, 4)
    with pytest.raises(ValueError, match="not navigable"):
        t.apply(2, 2, 0, 2)
    assert t.nearest_legal(2, 2, 0, 2) in (1, 3)  # 45 degrees off the blocked direction
    assert t.idle_mask(5).tolist() == [0, 0, 0, 0, 0, 1, 0, 0]
    assert make_moves(nav, "waypoint", turn_rate_dps=45.0, cell_time_s=8.0) is \
        make_moves(nav, "waypoint", turn_rate_dps=45.0, cell_time_s=8.0)  # cached
    assert isinstance(make_moves(nav), MoveTable)
    with pytest.raises(ValueError, match="turn_rate_dps"):
        WaypointMoveTable(nav, turn_rate_dps=0.0)


@pytest.mark.parametrize("bad, match", [("wheels", "move_model"), (["heading"], "one per vehicle"),
                                        (["heading", "boat", "heading"], "move_model")])
def test_bad_move_model_is_a_clear_error(bad, match):
    with pytest.raises(ValueError, match=match):
        make_env(move_model=bad)
    with pytest.raises(ValueError, match="turn_rate_dps"):
        make_env(move_model="waypoint", turn_rate_dps=-1)


def test_spaces_follow_each_vehicles_model():
    env = make_env(move_model=["heading", "waypoint", "waypoint"])
    assert env.action_space("usv_0").n == 3 and env.action_space("usv_1").n == 8
    assert env.action_space("usv_1") is env.action_space("usv_1")
    assert env.action_space("usv_1") is not env.action_space("usv_2")  # one object per agent
    obs, _ = env.reset(seed=0)
    assert obs["usv_0"]["action_mask"].shape == (3,) and obs["usv_2"]["action_mask"].shape == (8,)
    assert env.observation_space("usv_1")["action_mask"].shape == (8,)
    with pytest.raises(ValueError, match=r"outside Discrete\(3\)"):
        env.step({"usv_0": 5, "usv_1": 4, "usv_2": 4})
    assert channel_env.default_config()["move_model"] == "heading"  # the product's default


def test_parallel_api_with_waypoint_vehicles():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(make_env(move_model=["waypoint", "heading", "waypoint"]), num_cycles=100)


def test_a_move_lasts_the_turn_plus_the_leg():
    env = make_env(n_vehicles=1, move_model="waypoint", turn_rate_dps=30.0)
    obs, infos = env.reset(seed=0, options={"start_poses": [(5, 2, 4)]})  # heading down
    leg = 20.0 / 2.4
    _, _, _, _, infos = env.step({"usv_0": 4})  # straight on: no turn
    assert infos["usv_0"]["dt_s"] == pytest.approx(leg)
    _, _, _, _, infos = env.step({"usv_0": 1})  # up-right: 135 degrees at 30 deg/s = 4.5 s, then a diagonal
    assert infos["usv_0"]["dt_s"] == pytest.approx(4.5 + math.sqrt(2) * leg)
    s = env.unwrapped.episode_summary()
    assert s.poses[0] == (5, 3, 1)
    assert s.distance_per_vehicle_m[0] == pytest.approx(20.0 + 20.0 * math.sqrt(2))  # turning runs no distance
    # time in cells (the simulator's own account): the turn is spent on the cell the vehicle turned on
    m = simulator(env)
    tic = m.time_in_cells_now()[0]
    assert tic.sum() == pytest.approx(m.t) and tic[6 * 10 + 2] == pytest.approx(0.5 * leg + 4.5 + 0.5 * math.sqrt(2) * leg)


def test_same_seed_same_episode_with_waypoint_moves():
    def play(seed):
        env = make_env(move_model="waypoint")
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        while env.agents:
            obs, r, *_ , infos = env.step(random_actions(env, obs, rng))
            out.append((env.unwrapped.mission_time_s, env.unwrapped.episode_summary().poses))
        return out

    assert play(3) == play(3)


def test_lawnmower_on_waypoint_moves_is_the_legs_plus_the_turns():
    b = straight_map(rows=12, cols=6, channel=(5,))
    cell_s = 20.0 / 2.4
    legs = lawnmower_time_s(b, 1, model="waypoints")  # the lanes' straight legs from the first lane cell
    transit = 3 * cell_s  # the default start pose is (0, 3): three cells west along the start edge
    fast = lawnmower_time_s(b, 1, move_model="waypoint", turn_rate_dps=1e9)
    assert fast == pytest.approx(legs + transit, rel=1e-6)  # straight legs, nothing else, when turns are free
    slow = lawnmower_time_s(b, 1, move_model="waypoint", turn_rate_dps=45.0)
    # turns at 45 deg/s (2 s per 90 degrees): west and back down at the start (4 s), then 5 lane ends of
    # two 90-degree turns each (20 s)
    assert slow == pytest.approx(legs + transit + 24.0)
    assert lawnmower_time_s(b, 1) > slow  # heading-constrained U-turns cost more than turning in place


@pytest.mark.parametrize("policy", ["lawnmower", "pbacs", "ucb"])
def test_scripted_policies_drive_waypoint_vehicles(policy):
    env = make_env(straight_map(), n_vehicles=2, move_model="waypoint", max_time_s=1500.0)
    res = run_episode(env, policy, seed=0)  # run_episode raises on any masked move
    assert res.found and res.valid


def test_a_model_trained_before_move_models_runs_only_with_heading_moves():
    from baselines.rl.model_file import mismatches, recorded_config

    old = recorded_config(channel_env.default_config())
    del old["move_model"], old["turn_rate_dps"]  # a record written before the keys existed
    assert mismatches(old, channel_env.default_config()) == []
    cfg = {**channel_env.default_config(), "move_model": "waypoint"}
    assert [m.split(":")[0] for m in mismatches(old, cfg)] == ["move_model"]  # its Discrete(3) policy would not fit
