"""The env's read surface: ``env.unwrapped.episode_summary()`` against the mission it summarises."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import channel_env
from agents.runner import run_episode
from tests.conftest import simulator


def _bathy():
    d = np.full((12, 8), 10.0)
    d[:, 3] = 25.0
    return channel_env.Bathymetry(d, cell_size_m=20.0, name="summary-test")


def test_summary_before_reset_is_an_error():
    env = channel_env.parallel_env(scenario=_bathy(), n_vehicles=2, estimator="cell_kalman")
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.episode_summary()


def test_summary_matches_the_mission_and_the_infos_mid_episode():
    env = channel_env.parallel_env(scenario=_bathy(), n_vehicles=2, estimator="cell_kalman")
    obs, infos = env.reset(seed=3)
    for _ in range(6):
        obs, _, _, _, infos = env.step(dict.fromkeys(env.agents, 1))
    s = env.unwrapped.episode_summary()
    m = simulator(env)  # the summary against the simulator's own state
    assert s.agents == ("usv_0", "usv_1") and s.n_vehicles == 2 and s.map_name == "summary-test"
    assert s.mission_time_s == m.t == infos["usv_0"]["mission_time_s"] > 0
    assert s.poses == tuple((int(r), int(c), int(h)) for r, c, h in zip(m.r, m.c, m.h))
    assert s.tracks == tuple(tuple(t) for t in m.track) and len(s.tracks[0]) > 1
    for i, a in enumerate(s.agents):
        assert s.distance_per_vehicle_m[i] == pytest.approx(infos[a]["distance_m"])
        assert s.messages_per_vehicle[i] == infos[a]["messages"]
        assert s.bytes_per_vehicle[i] == infos[a]["bytes"]
    assert s.distance_m == pytest.approx(sum(infos[a]["distance_m"] for a in s.agents))
    assert s.radio["messages_sent"] == s.messages
    assert not s.done and not s.found and s.channel == () and s.found_by is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.mission_time_s = 0.0
    assert pickle.loads(pickle.dumps(s)) == s
    assert hash(s) == hash(pickle.loads(pickle.dumps(s)))


def test_summary_of_a_finished_mission_is_what_run_episode_reports():
    env = channel_env.parallel_env(scenario=_bathy(), n_vehicles=2, estimator="cell_kalman")
    res = run_episode(env, "pbacs", seed=0)
    s = env.unwrapped.episode_summary()
    assert s.done and s.found and s.valid and not s.timed_out
    assert s.found_by in s.agents
    assert list(s.channel) == res.channel and all(c == 3 for _, c in s.channel)
    assert (s.mission_time_s, s.distance_m, s.messages, s.bytes) == \
        (res.mission_time_s, res.distance_m, res.messages, res.bytes)
    assert 0 < s.time_on_channel_frac == res.time_on_channel_frac <= 1
    assert s.threshold_ft == env.unwrapped.bathymetry.threshold_ft
