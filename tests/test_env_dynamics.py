"""Vehicles, time, masks, edges, rewards and bad input of channel_search_v0."""

from __future__ import annotations

import math

import numpy as np
import pytest

import channel_env
from channel_env.kinematics import MoveTable
from tests.conftest import make_env, no_channel_map, random_actions, simulator, straight_map

STEP = 20.0 / 2.4  # 8.333 s per straight cell


def test_straight_run_of_k_cells_takes_exactly_k_steps():
    bathy = straight_map(rows=15, cols=10)
    env = make_env(bathy, n_vehicles=1, map_period_s=1e6)
    obs, infos = env.reset(seed=0, options={"start_poses": [(0, 2, 4)]})
    k = 0
    while env.agents and k < 14:
        obs, rew, term, trunc, infos = env.step({"usv_0": 1})
        k += 1
        assert infos["usv_0"]["mission_time_s"] == pytest.approx(k * STEP, abs=1e-9)
        assert rew["usv_0"] == pytest.approx(-STEP / 1000.0, abs=1e-12)
    assert k == 14
    assert env.unwrapped.episode_summary().poses[0][:2] == (14, 2)


def test_diagonal_move_takes_sqrt2_steps():
    env = make_env(n_vehicles=1, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(0, 4, 4)]})
    _, _, _, _, infos = env.step({"usv_0": 0})  # ahead-left of heading 4 is heading 3 (down-right)
    assert infos["usv_0"]["mission_time_s"] == pytest.approx(math.sqrt(2) * STEP, abs=1e-9)
    assert env.unwrapped.episode_summary().poses[0] == (1, 5, 3)


def test_step_ends_at_next_arrival_and_non_deciders_get_the_idle_mask():
    env = make_env(n_vehicles=2, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(0, 2, 4), (0, 6, 4)]})
    obs, _, _, _, infos = env.step({"usv_0": 1, "usv_1": 0})  # straight vs diagonal
    assert infos["usv_0"]["needs_action"] and not infos["usv_1"]["needs_action"]
    np.testing.assert_array_equal(obs["usv_1"]["action_mask"], [0, 1, 0])
    assert infos["usv_0"]["mission_time_s"] == pytest.approx(STEP)
    obs, _, _, _, infos = env.step({"usv_0": 1, "usv_1": 2})  # usv_1's action is ignored
    assert env.unwrapped.episode_summary().poses[1] == (1, 7, 3)  # the diagonal it began: (0, 6) -> (1, 7)
    assert infos["usv_1"]["needs_action"] and not infos["usv_0"]["needs_action"]
    assert infos["usv_1"]["mission_time_s"] == pytest.approx(math.sqrt(2) * STEP)


def test_simultaneous_arrivals_decide_on_the_same_step():
    env = make_env(n_vehicles=3, map_period_s=1e6)
    env.reset(seed=0)
    _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 1))
    assert all(infos[a]["needs_action"] for a in env.agents)


def test_forced_turn_at_the_goal_edge():
    bathy = straight_map(rows=6, cols=5, channel=(2,))
    table = MoveTable(bathy.navigable)
    # Heading down on the bottom row: nothing ahead; the turn goes to d+2 = 6 (left) first.
    np.testing.assert_array_equal(table.mask[5, 2, 4], [0, 1, 0])
    assert table.forced[5, 2, 4] and table.next_heading[5, 2, 4, 1] == 6
    # In the bottom-left corner heading down-left (5): d+2 = 7 (up-left) is off-grid, d+3 = 0 (up) is first.
    assert table.forced[5, 0, 5] and table.next_heading[5, 0, 5, 1] == 0
    env = make_env(bathy, n_vehicles=1, map_period_s=1e6)
    obs, _ = env.reset(seed=0, options={"start_poses": [(5, 2, 4)]})
    np.testing.assert_array_equal(obs["usv_0"]["action_mask"], [0, 1, 0])
    env.step({"usv_0": 1})
    assert env.unwrapped.episode_summary().poses[0] == (5, 1, 6)


def test_mask_never_leaves_the_navigable_area_and_is_never_empty():
    d = np.full((9, 7), 12.0)
    d[0:3, 0:2] = np.nan
    d[5, 3] = np.nan
    d[8, 6] = np.nan
    bathy = channel_env.Bathymetry(d, 20.0)
    table = MoveTable(bathy.navigable)
    for r in range(9):
        for c in range(7):
            if not bathy.navigable[r, c]:
                continue
            for h in range(8):
                m = table.mask[r, c, h]
                assert m.any()
                for a in np.flatnonzero(m):
                    r2, c2, _ = table.apply(r, c, h, int(a))
                    assert bathy.navigable[r2, c2]


def test_default_start_poses_have_all_moves_legal():
    for n in (1, 3, 8):
        env = make_env(n_vehicles=n)
        obs, _ = env.reset(seed=0)
        for a in env.agents:
            np.testing.assert_array_equal(obs[a]["action_mask"], [1, 1, 1])


def test_illegal_action_falls_back_to_nearest_legal_move():
    bathy = straight_map(rows=6, cols=5, channel=(2,))
    env = make_env(bathy, n_vehicles=1, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(0, 4, 4)]})  # right edge: ahead-left (down-right) is off
    _, _, _, _, infos = env.step({"usv_0": 0})
    assert infos["usv_0"]["illegal_action"] is True
    assert env.unwrapped.episode_summary().poses[0] == (1, 4, 4)  # ahead instead
    _, _, _, _, infos = env.step({"usv_0": 1})
    assert infos["usv_0"]["illegal_action"] is False


def test_illegal_action_raises_when_asked():
    bathy = straight_map(rows=6, cols=5, channel=(2,))
    env = make_env(bathy, n_vehicles=1, illegal_action="raise")
    env.reset(seed=0, options={"start_poses": [(0, 4, 4)]})
    with pytest.raises(ValueError, match="masked out"):
        env.step({"usv_0": 0})


@pytest.mark.parametrize("bad", [3, -1, 1.5, "1", None, True, 1.0, np.float64(1.0), np.float32(2.0), np.array([1]),
                                 np.bool_(True), 1 + 0j])
def test_action_outside_the_space_raises(bad):
    env = make_env(n_vehicles=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside Discrete"):
        env.step({"usv_0": bad, "usv_1": 1})


def test_missing_and_unknown_agents_raise():
    env = make_env(n_vehicles=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing live agent"):
        env.step({"usv_0": 1})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"usv_0": 1, "usv_1": 1, "usv_9": 1})
    with pytest.raises(TypeError):
        env.step([1, 1])


def test_numpy_integer_actions_are_accepted():
    # np.int8(2) must act as action 2 (ahead-right: heading 4 -> 5, which is down-left on the grid for a
    # vehicle heading down) and np.int64(1) as ahead; breaks if numpy integers are rejected or mapped
    # to another action.
    env = make_env(n_vehicles=2, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(2, 3, 4), (2, 7, 4)]})
    env.step({"usv_0": np.int64(1), "usv_1": np.int8(2)})
    assert env.unwrapped.episode_summary().poses[0] == (3, 3, 4)     # ahead: straight down
    env.step({"usv_0": 1, "usv_1": 0})                               # usv_1 is still on its diagonal
    assert env.unwrapped.episode_summary().poses[1] == (3, 6, 5)     # ahead-right from heading 4


def test_unknown_config_key_and_bad_values_raise():
    with pytest.raises(ValueError, match="unknown config key.*'n_vehicle'.*did you mean 'n_vehicles'"):
        channel_env.parallel_env(n_vehicle=3)
    for key, value in [("n_vehicles", 0), ("n_vehicles", 17), ("n_vehicles", 2.5), ("speed_mps", -1),
                       ("max_time_s", float("nan")), ("drop_prob", 1.5), ("window", 10),
                       ("illegal_action", "ignore"), ("estimator", "kriging"), ("actuation_noise", 1)]:
        with pytest.raises(ValueError, match=key):
            channel_env.parallel_env(scenario=straight_map(), **{key: value})


def test_unknown_scenario_raises_with_the_valid_names():
    with pytest.raises(ValueError, match="paper-1"):
        channel_env.parallel_env(scenario="paper-99")


def test_bad_start_poses_raise():
    env = make_env(n_vehicles=2)
    with pytest.raises(ValueError, match="needs 2"):
        env.reset(seed=0, options={"start_poses": [(0, 1, 4)]})
    with pytest.raises(ValueError, match="not a navigable"):
        env.reset(seed=0, options={"start_poses": [(0, 1, 4), (99, 1, 4)]})
    with pytest.raises(ValueError, match="heading"):
        env.reset(seed=0, options={"start_poses": [(0, 1, 4), (0, 2, 9)]})


def test_timeout_is_a_truncation_exactly_at_the_limit():
    env = make_env(no_channel_map(), n_vehicles=2, max_time_s=100.0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    total = 0.0
    while env.agents:
        obs, rew, term, trunc, infos = env.step(random_actions(env, obs, rng))
        total += rew["usv_0"]
    assert all(trunc.values()) and not any(term.values())
    assert infos["usv_0"]["mission_time_s"] == 100.0
    assert infos["usv_0"]["found"] is False and env.unwrapped.channel.shape == (0, 2)
    assert total == pytest.approx(-100.0 / 1000.0)


def test_channel_found_terminates_with_bonus_and_valid_info():
    env = make_env(n_vehicles=1, map_period_s=40.0)
    obs, _ = env.reset(seed=0, options={"start_poses": [(0, 4, 4)]})
    total = 0.0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({"usv_0": 1})
        total += rew["usv_0"]
    info = infos["usv_0"]
    assert term["usv_0"] and not trunc["usv_0"]
    assert info["found"] and info["valid"]
    t = info["mission_time_s"]
    # 14 straight moves reach the goal row at 116.7 s (every channel cell sounded on the way);
    # the next map epoch, at 120 s, finds the channel.
    assert t == pytest.approx(120.0)
    assert total == pytest.approx(10.0 - t / 1000.0)
    assert env.unwrapped.bathymetry.is_valid_channel(env.unwrapped.channel)
    assert info["distance_m"] == pytest.approx(2.4 * 120.0)


def test_false_channel_gets_the_penalty(monkeypatch):
    env = make_env(no_channel_map(), n_vehicles=1, map_period_s=40.0)
    env.reset(seed=0)
    onboard = simulator(env).onboard[0]
    fake = [(r, 3) for r in range(12)]  # through the sill: not valid in the truth
    monkeypatch.setattr(onboard, "channel_test", lambda threshold_ft=None: fake)
    total = 0.0
    while env.agents:
        _, rew, term, _, infos = env.step({"usv_0": 1})
        total += rew["usv_0"]
    assert infos["usv_0"]["found"] and not infos["usv_0"]["valid"]
    assert total == pytest.approx(-10.0 - 40.0 / 1000.0)


def test_actuation_noise_follows_the_paper_probabilities():
    # The realised move of each intended action follows ACTUATION_PROBS within 4 binomial standard
    # errors: 20,000 draws per action from the mission's own noise (+-0.008 on 0.091), then a noisy
    # mission through env.step (about 1,000 moves per action at poses with all three moves legal).
    # A swapped row, a missing renormalisation or noise applied to the wrong action breaks it.
    from channel_env.kinematics import ACTUATION_PROBS

    bathy = channel_env.Bathymetry(np.full((14, 14), 12.0), 20.0)
    env = make_env(bathy, n_vehicles=1, actuation_noise=True, map_period_s=1e6, max_time_s=70_000.0,
                   node_reports=False)
    obs, _ = env.reset(seed=11, options={"start_poses": [(7, 7, 4)]})
    m = simulator(env)

    def check(counts):
        n = counts.sum(axis=1, keepdims=True)
        p = counts / n
        se = np.sqrt(ACTUATION_PROBS * (1 - ACTUATION_PROBS) / n)
        assert (np.abs(p - ACTUATION_PROBS) < 4 * se).all(), (p, ACTUATION_PROBS)

    direct = np.zeros((3, 3))
    for a in range(3):
        direct[a] = np.bincount([m._perturb(7, 7, 4, a) for _ in range(20_000)], minlength=3)
    check(direct)
    env.reset(seed=11, options={"start_poses": [(7, 7, 4)]})
    m = simulator(env)
    rng = np.random.default_rng(0)
    counts = np.zeros((3, 3))
    while env.agents:
        h = int(m.h[0])
        full = obs["usv_0"]["action_mask"].all()
        a = int(rng.integers(3)) if full else int(np.flatnonzero(obs["usv_0"]["action_mask"])[0])
        obs, *_ = env.step({"usv_0": a})
        if full:
            counts[a, (int(m.h[0]) - h + 1) % 8] += 1
    assert counts.sum(axis=1).min() > 900
    check(counts)


def test_config_is_read_only_and_configure_validates():
    # Breaks if env.config can be edited behind the env's back, or configure() lets anything through.
    env = make_env(n_vehicles=2)
    with pytest.raises(TypeError, match="read-only.*configure"):
        env.unwrapped.config["illegal_action"] = "raise"
    with pytest.raises(TypeError):
        env.unwrapped.config["estimator_options"]["x"] = 1
    with pytest.raises(AttributeError):
        env.unwrapped.config = {}
    poses = {"start_poses": [(0, 0, 0), (0, 5, 4)]}  # usv_0 faces the top edge: a forced turn, mask [0, 1, 0]
    env.reset(seed=0, options=poses)
    env.unwrapped.configure(illegal_action="raise")
    assert env.unwrapped.config["illegal_action"] == "raise"
    with pytest.raises(ValueError, match="masked out"):
        env.step({"usv_0": 0, "usv_1": 1})
    env.unwrapped.configure(illegal_action="fallback")
    env.reset(seed=0, options=poses)
    _, _, _, _, infos = env.step({"usv_0": 0, "usv_1": 1})
    assert infos["usv_0"]["illegal_action"] and not infos["usv_1"]["illegal_action"]
    with pytest.raises(ValueError, match="fixed once the env is built"):
        env.unwrapped.configure(max_time_s=10.0)
    with pytest.raises(ValueError, match="illegal_action"):
        env.unwrapped.configure(illegal_action="ignore")
    with pytest.raises(ValueError, match="render_vehicle"):
        env.unwrapped.configure(render_vehicle=2)
    assert env.unwrapped.config["illegal_action"] == "fallback"  # a refused change changes nothing
    plain = env.unwrapped.config.to_dict()
    plain["max_time_s"] = 1.0  # a copy: the env's config is untouched
    assert env.unwrapped.config["max_time_s"] == 8000.0
def test_wake_at_ends_a_step_early():
    env = make_env(n_vehicles=2, map_period_s=1e6)
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 1))
    radio = env.unwrapped.radio("usv_0")
    t0 = radio.now()
    radio.wake_at(t0 + 2.0)
    _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 1))
    assert infos["usv_0"]["mission_time_s"] == pytest.approx(t0 + 2.0)
    assert not any(infos[a]["needs_action"] for a in env.agents)
    _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 1))
    assert infos["usv_0"]["mission_time_s"] == pytest.approx(t0 + STEP)


def test_random_map_changes_with_the_reset_seed():
    env = channel_env.parallel_env(scenario="random", estimator="cell_kalman", n_vehicles=2)
    env.reset(seed=1)
    a = env.unwrapped.bathymetry
    env.reset(seed=2)
    b = env.unwrapped.bathymetry
    env.reset(seed=1)
    c = env.unwrapped.bathymetry
    assert a.shape != b.shape or not np.array_equal(a.depth_ft, b.depth_ft, equal_nan=True)
    np.testing.assert_array_equal(a.depth_ft, c.depth_ft)


def test_dt_s_is_each_steps_mission_seconds():
    # Breaks if dt_s is not the step's own duration (e.g. the cumulative time, or missing after reset).
    env = make_env(n_vehicles=2, max_time_s=400.0)
    obs, infos = env.reset(seed=3)
    assert all(infos[a]["dt_s"] == 0.0 for a in env.agents)
    rng = np.random.default_rng(0)
    t_prev, seen = 0.0, set()
    while env.agents:
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
        for a, d in infos.items():
            assert d["dt_s"] == pytest.approx(d["mission_time_s"] - t_prev, abs=1e-9)
            assert d["dt_s"] > 0.0
        t_prev = next(iter(infos.values()))["mission_time_s"]
        seen.update(round(d["dt_s"], 2) for d in infos.values())
    assert t_prev == pytest.approx(400.0)
    cell_s = 20.0 / env.config["speed_mps"]
    assert round(cell_s, 2) in seen or round(cell_s * 2 ** 0.5, 2) in seen  # a whole straight or diagonal move


def test_info_keys_and_types_are_the_same_on_every_step():
    # Breaks TorchRL's PettingZooWrapper (it builds its info spec from the reset infos) if a key
    # appears only at the end or a value changes shape.
    env = make_env(n_vehicles=2, max_time_s=200.0)
    obs, infos = env.reset(seed=1)
    keys = {k: type(v) for k, v in infos["usv_0"].items()}
    rng = np.random.default_rng(1)
    while env.agents:
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
        for d in infos.values():
            assert {k: type(v) for k, v in d.items()} == keys
