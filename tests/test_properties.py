"""Property-based tests (hypothesis): random configurations, faults and legal actions on small maps.

Each example builds a small random map and a random configuration (vehicles, estimator, link and sonar
faults, failures, actuation noise), plays random legal actions to the end and checks, on every step:
vehicles on navigable cells, time never going backwards, observations inside their space and finite,
beliefs without NaN; and that the mission ends by ``max_time_s``. Few examples, small maps: cheap.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import channel_env
from tests.conftest import simulator

MAX_T = 400.0


@st.composite
def configs(draw):
    rows, cols = draw(st.integers(6, 12)), draw(st.integers(5, 9))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    depth = rng.uniform(2.0, 35.0, (rows, cols))
    if draw(st.booleans()):  # some land (NaN), never on the start and goal rows
        land = rng.random((rows, cols)) < 0.15
        land[[0, -1], :] = False
        depth[land] = np.nan
    bathy = channel_env.Bathymetry(depth, 20.0, name="prop")
    n = draw(st.integers(1, 3))
    names = [f"usv_{i}" for i in range(n)]
    cfg = {
        "scenario": bathy, "n_vehicles": n, "max_time_s": MAX_T,
        "estimator": draw(st.sampled_from(["cell_kalman", "exact_gp"])),
        "drop_prob": draw(st.sampled_from([0.0, 0.3, 1.0])),
        "latency_s": draw(st.sampled_from([0.0, 2.5])),
        "comms_range_m": draw(st.sampled_from([0.0, 30.0, 5000.0])),
        "sonar_dropout_prob": draw(st.sampled_from([0.0, 0.5])),
        "sonar_outlier_prob": draw(st.sampled_from([0.0, 0.05])),
        "sonar_outlier_ft": draw(st.sampled_from([None, 15.0])),
        "nav_jitter_std_m": draw(st.sampled_from([0.0, 5.0])),
        "actuation_noise": draw(st.booleans()),
        "outlier_gate_k": draw(st.sampled_from([None, 5.0])),
        "max_message_bytes": draw(st.sampled_from([None, 300])),
    }
    if draw(st.booleans()):
        cfg["vehicle_failures"] = {draw(st.sampled_from(names)): draw(st.floats(0.0, MAX_T * 1.2))}
    if draw(st.booleans()):
        t0 = draw(st.floats(0.0, MAX_T))
        cfg["link_blackouts"] = [[t0, t0 + draw(st.floats(1.0, 200.0))]]
    if draw(st.booleans()):
        cfg["comms_range_schedule"] = [[50.0, draw(st.floats(0.0, 500.0))], [150.0, 5000.0]]
    if draw(st.booleans()):
        cfg["sonar_bias_ft"] = {names[0]: draw(st.floats(-5.0, 5.0))}
    return cfg, seed


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configs())
def test_random_configurations_and_legal_actions_keep_the_invariants(case):
    cfg, seed = case
    env = channel_env.parallel_env(**cfg)
    obs, infos = env.reset(seed=seed)
    m = simulator(env)  # white-box: the invariants include the cell each vehicle is moving to
    nav = env.unwrapped.bathymetry.navigable
    rng = np.random.default_rng(seed)
    t_prev, steps = 0.0, 0
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rew, terms, truncs, infos = env.step(acts)
        steps += 1
        assert m.t >= t_prev - 1e-12  # time never goes backwards
        t_prev = m.t
        assert m.t <= MAX_T + 1e-9
        for i in range(m.n):  # every vehicle (failed ones too) is on a navigable cell
            assert nav[m.r[i], m.c[i]] and nav[m.dest_r[i], m.dest_c[i]]
        for a, o in obs.items():
            space = env.observation_space(a)
            assert space.contains(o), a
            assert np.isfinite(o["observation"]).all()
        for a in env.possible_agents:
            v = env.unwrapped.onboard(a)
            assert not np.isnan(v.mean).any() and not np.isnan(v.var).any()
        assert all(math.isfinite(r) for r in rew.values())
        assert steps < 10_000
    assert m.done and (m.truncated or m.channel is not None or m.all_failed)
    if m.truncated:
        assert m.t == MAX_T
