"""Fault injection (channel_env.sim.faults): failed vehicles, link blackouts, range schedules, sonar faults."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import POLICIES, make_team, run_episode
from channel_env.onboard import codec
from channel_env.sim.faults import FaultPlan
from channel_env.sim.radio import RadioMedium
from channel_env.sim.sonar import Sonar
from tests.conftest import make_env, random_actions, simulator


def two_channel_map():
    d = np.full((15, 10), 12.0)
    d[:, 2] = 23.0
    d[:, 7] = 23.0
    return channel_env.Bathymetry(d, 20.0, name="two-channels")


# ----------------------------------------------------------------- failed vehicles
def test_a_failed_vehicle_is_terminated_removed_and_silent():
    env = make_env(vehicle_failures={"usv_1": 60.0}, map_period_s=20.0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    u = env.unwrapped
    seen_term = None
    while env.agents and u.mission_time_s < 60.0 - 1e-6:
        obs, rew, terms, truncs, infos = env.step(random_actions(env, obs, rng))
        if terms.get("usv_1"):
            seen_term = u.mission_time_s
    # the step it fails: terminations True for it only, its obs/reward/info still there; then it is gone
    assert seen_term is not None and abs(seen_term - 60.0) < 1e-6
    assert "usv_1" in obs and "usv_1" in rew and "usv_1" in infos
    assert not terms["usv_0"] and not terms["usv_2"]
    assert env.agents == ["usv_0", "usv_2"]
    before = u.episode_summary()
    while env.agents:
        obs, *_ = env.step(random_actions(env, obs, rng))
    # it never sends again, never moves, and the others ran on to the end
    after = u.episode_summary()
    assert after.messages_per_vehicle[1] == before.messages_per_vehicle[1]
    assert after.distance_per_vehicle_m[1] == before.distance_per_vehicle_m[1]
    assert after.distance_per_vehicle_m[0] > before.distance_per_vehicle_m[0]
    assert after.poses[1] == before.poses[1] and after.tracks[1] == before.tracks[1]
    assert after.mission_time_s > 60.0 and after.alive == (True, False, True)


def test_a_failed_vehicle_receives_nothing():
    env = make_env(vehicle_failures={"usv_0": 10.0}, map_period_s=20.0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    while env.agents and env.unwrapped.mission_time_s < 200:
        obs, *_ = env.step(random_actions(env, obs, rng))
    r0 = env.unwrapped.radio("usv_0")
    assert r0.counts["messages_received"] == 0 and not r0.inbox
    assert env.unwrapped.radio("usv_1").counts["messages_sent"] > 0  # the others did talk


def test_every_vehicle_failing_ends_the_mission_without_a_bonus():
    env = make_env(failure_rate_per_h=1000.0)  # mean time to failure 3.6 s
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    total, terminated = 0.0, set()
    while env.agents:
        obs, rew, terms, truncs, _ = env.step(random_actions(env, obs, rng))
        total += sum(rew.values()) / len(rew)
        terminated |= {a for a, v in terms.items() if v}
        assert not any(truncs.values())
    s = env.unwrapped.episode_summary()
    assert s.all_failed and s.done and not s.timed_out and not s.found
    assert terminated == set(env.possible_agents)
    assert total > -1.0  # only the time penalty (a few seconds), not reward_false


def test_random_failures_come_from_the_seed():
    def times(seed):
        env = make_env(failure_rate_per_h=20.0)
        env.reset(seed=seed)
        return simulator(env).faults.fail_t.copy()

    a, b, c = times(5), times(5), times(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c) and np.isfinite(a).all()


def test_faults_leave_the_fault_free_episode_unchanged():
    """Adding the faults' generator must not shift the other streams (same seed, same episode)."""
    def track(**cfg):
        env = make_env(**cfg)
        obs, _ = env.reset(seed=2)
        rng = np.random.default_rng(0)
        for _ in range(20):
            obs, *_ = env.step(random_actions(env, obs, rng))
        return env.unwrapped.episode_summary().tracks, env.unwrapped.onboard("usv_0").mean.copy()

    (t1, m1), (t2, m2) = track(), track(vehicle_failures={"usv_2": 1e5})
    assert t1 == t2 and np.array_equal(m1, m2)


def test_pbacs_releases_the_path_of_a_failed_vehicle():
    env = channel_env.parallel_env(scenario=two_channel_map(), n_vehicles=3, estimator="cell_kalman",
                                   illegal_action="raise", vehicle_failures={"usv_0": 130.0})
    u = env.unwrapped
    obs, infos = env.reset(seed=1)
    team = make_team(env, POLICIES["pbacs"], np.random.SeedSequence([1, 0x5EED]))
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
    p0 = team.policies["usv_0"]
    assert any(k == "won" and t < 130 for t, k, _ in p0.events)  # it held a path when it failed
    for a in ("usv_1", "usv_2"):
        ev = team.policies[a].events
        released = [t for t, k, j in ev if k == "released" and j == 0]
        assert released and released[0] > 130.0
        assert 0 not in team.policies[a].book.latest
    assert u.episode_summary().valid


@pytest.mark.parametrize("policy", ["pbacs", "lawnmower", "ucb"])
def test_every_method_finishes_with_a_vehicle_failed(policy):
    env = make_env(vehicle_failures={"usv_1": 40.0})
    r = run_episode(env, policy, seed=0)
    assert r.found and r.valid and not r.timed_out
    assert list(env.unwrapped.episode_summary().alive) == [True, False, True]


# ----------------------------------------------------------------- links
def _medium(n=3, faults=None, positions=None, **kw):
    pos = positions if positions is not None else (lambda t: np.array([[0.0, 0.0], [100.0, 0.0], [400.0, 0.0]]))
    clock = {"t": 0.0}
    med = RadioMedium([f"usv_{i}" for i in range(n)], pos, np.random.default_rng(0), clock=lambda: clock["t"],
                      faults=faults, **kw)
    return med, clock


def _plan(**cfg):
    full = channel_env.config.make_config({"n_vehicles": 3, **cfg})
    return FaultPlan(full, ["usv_0", "usv_1", "usv_2"], np.random.default_rng(0))


def test_blackout_windows_cut_all_links_or_one_vehicles():
    med, clock = _medium(faults=_plan(link_blackouts=[[10, 20], [30, 40, "usv_2"]]))
    for t, expect in ((5, 3), (10, 0), (19.9, 0), (20, 3), (35, 1), (40, 3)):
        clock["t"] = t
        before = med.totals()["messages_received"]
        med.send(0, b"x", "t", None)
        med.send(1, b"x", "t", None)
        for j in range(3):
            med.deliver(j)
        got = med.totals()["messages_received"] - before
        # 2 senders x 2 receivers = 4 when linked; usv_2 cut -> only usv_0 <-> usv_1 (2); all cut -> 0
        assert got == {3: 4, 0: 0, 1: 2}[expect], (t, got)
    assert med.totals()["dropped_blackout"] == 2 * 2 * 2 + 2


def test_range_schedule_is_piecewise_constant():
    med, clock = _medium(faults=_plan(comms_range_m=50.0, comms_range_schedule=[[100, 150], [200, 1000]]),
                         max_separation_m=5000.0)
    for t, pairs in ((0, 0), (99, 0), (100, 1), (199, 1), (200, 3)):
        clock["t"] = t
        assert med.in_range().sum() // 2 == pairs, t


def test_a_chunked_message_arrives_whole_or_not_at_all():
    med, clock = _medium(drop_prob=0.5, chunk_chars=64)
    payload = bytes(range(256)) * 3  # ~ 20 chunks of 64 characters
    assert len(codec.encode("usv_0", "t", payload, 0, chunk_chars=64)) > 10
    for k in range(200):
        clock["t"] = float(k)
        med.send(0, payload, "t", None)
    got = med.radios[1].receive("t") + med.radios[2].receive("t")
    assert 0 < len(got) < 400 and all(m.payload == payload for m in got)
    c = med.radios[0].counts
    assert c["dropped_random"] + len(got) == 400


def test_oversize_messages_are_dropped_and_counted_in_infos():
    env = make_env(max_message_bytes=200)  # share_soundings messages are larger
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
    assert infos["usv_0"]["dropped_oversize"] == env.unwrapped.radio("usv_0").counts["dropped_size"] > 0
    assert env.unwrapped.episode_summary().radio["messages_received"] == 0


def test_pbacs_survives_a_blackout_for_all():
    env = make_env(link_blackouts=[[20.0, 400.0]])
    r = run_episode(env, "pbacs", seed=0)
    assert r.found and r.valid
    assert env.unwrapped.episode_summary().radio["dropped_blackout"] > 0


# ----------------------------------------------------------------- sonar and navigation
def test_outliers_of_a_fixed_magnitude_keep_full_confidence():
    t = np.arange(20000) / 10
    d, c = Sonar(noise_std_ft=0.0, outlier_prob=0.1, outlier_ft=15.0).read(t, np.full(t.size, 20.0),
                                                                           np.random.default_rng(0))
    off = d != 20.0
    assert abs(off.mean() - 0.1) < 0.02 and (c == 100).all()
    assert set(np.round(d[off] - 20.0, 9)) == {-15.0, 15.0}


def test_sonar_bias_and_navigation_jitter():
    def soundings(**cfg):
        env = make_env(n_vehicles=2, sonar_noise_std_ft=0.0, outlier_gate_k=None, map_period_s=1e6, **cfg)
        env.reset(seed=0, options={"start_poses": [(0, 2, 4), (0, 7, 4)]})
        m = simulator(env)
        m.apply(0, 1)
        m.apply(1, 1)
        ts, xy, depth, conf, cells, _ = m._pending[0]
        return m, xy, depth, cells

    m, xy, depth, cells = soundings(sonar_bias_ft={"usv_0": 3.0})
    np.testing.assert_allclose(depth, m.depth_flat[cells] + 3.0)
    _, xy0, _, cells0 = soundings()
    _, xyj, dj, cellsj = soundings(nav_jitter_std_m=30.0)
    assert np.std(xyj - xy0) > 10.0
    assert (cellsj != cells0).any()  # filed under other cells: the depth is still the true cell's
    _, _, d0, _ = soundings()
    np.testing.assert_array_equal(dj, d0)


def test_reset_options_override_faults_for_one_episode():
    env = make_env()
    env.reset(seed=0, options={"vehicle_failures": {"usv_2": 5.0}})
    assert simulator(env).faults.fail_t[2] == 5.0
    env.reset(seed=0)
    assert np.isinf(simulator(env).faults.fail_t).all()
    with pytest.raises(ValueError, match="vehicle_failures.*usv_9"):
        env.reset(seed=0, options={"vehicle_failures": {"usv_9": 5.0}})


@pytest.mark.parametrize("cfg, match", [
    ({"vehicle_failures": {"usv_3": 1.0}}, "does not exist"),
    ({"vehicle_failures": {"boat": 1.0}}, "not a vehicle"),
    ({"vehicle_failures": {"usv_0": -1.0}}, "failure time of usv_0"),
    ({"vehicle_failures": [["usv_0"]]}, "pair"),
    ({"vehicle_failures": 5}, "dict"),
    ({"failure_rate_per_h": -0.1}, "failure_rate_per_h"),
    ({"failure_rate_per_h": float("nan")}, "failure_rate_per_h"),
    ({"link_blackouts": [[5, 5]]}, "end after"),
    ({"link_blackouts": [[1, 2, 3, 4]]}, "window"),
    ({"link_blackouts": "all"}, "list"),
    ({"comms_range_schedule": [[10, 100], [5, 200]]}, "increase"),
    ({"comms_range_schedule": [[10, -1]]}, "range"),
    ({"comms_range_schedule": []}, "non-empty"),
    ({"sonar_outlier_ft": 0}, "sonar_outlier_ft"),
    ({"sonar_bias_ft": {"usv_0": float("inf")}}, "bias of usv_0"),
    ({"sonar_bias_ft": [1.0]}, "dict"),
    ({"nav_jitter_std_m": -1}, "nav_jitter_std_m"),
    ({"outlier_gate_k": 0}, "outlier_gate_k"),
])
def test_fault_keys_are_validated(cfg, match):
    with pytest.raises(ValueError, match=match):
        make_env(**cfg)


def test_fault_keys_accept_indices_and_lists():
    env = make_env(vehicle_failures=[[2, 30.0], ["usv_0", 20.0], ["usv_2", 10.0]])
    assert dict(env.config["vehicle_failures"]) == {"usv_0": 20.0, "usv_2": 10.0}  # earliest time per vehicle


def test_the_lawnmower_covers_a_failed_teammates_strip():
    # the channel lies in usv_1's strip (columns 5-9); usv_1 fails at 30 s. Without the takeover usv_0
    # re-sweeps its own strip until the time limit; with it, usv_0 covers the orphaned strip and finds it.
    from tests.conftest import straight_map

    def run(**opts):
        env = make_env(straight_map(channel=(7, 8)), n_vehicles=2, max_time_s=3000.0,
                       vehicle_failures={"usv_1": 30.0})
        return run_episode(env, "lawnmower", seed=0, **opts)

    assert not run(cover_silent_s=None).found
    r = run()
    assert r.found and r.valid


def test_mdkc_consensus_goes_on_with_whoever_answers():
    # usv_2 fails at 50 s; usv_0 and usv_1 keep publishing map epochs fused from each other's messages
    env = make_env(estimator="exact_gp", vehicle_failures={"usv_2": 50.0})
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    u = env.unwrapped
    used_at_50 = None
    while env.agents and u.mission_time_s < 400:
        obs, *_ = env.step(random_actions(env, obs, rng))
        if used_at_50 is None and u.mission_time_s >= 50:
            used_at_50 = u.onboard("usv_0").stats["messages_used"]
            epochs_at_50 = u.onboard("usv_0").version
    v0 = u.onboard("usv_0")
    assert v0.version >= epochs_at_50 + 8  # a 40 s round each: no waiting on the silent vehicle
    # n_iterations = 3 per round, each fusing the one live teammate's message (3 per round; 6 with two)
    gained = v0.stats["messages_used"] - used_at_50
    rounds = v0.version - epochs_at_50
    assert 2 * rounds <= gained <= 3 * rounds + 3
    assert u.onboard("usv_2").version == epochs_at_50  # the failed one froze


def test_pettingzoo_api_tests_pass_with_vehicles_failing():
    # agents leaving mid-episode: the parallel API test and the AEC wrapper's API test accept it
    from pettingzoo.test import api_test, parallel_api_test
    from pettingzoo.utils.conversions import parallel_to_aec

    parallel_api_test(make_env(vehicle_failures={"usv_1": 30.0, "usv_2": 60.0}), num_cycles=100)
    api_test(parallel_to_aec(make_env(vehicle_failures={"usv_1": 30.0})), num_cycles=100)
