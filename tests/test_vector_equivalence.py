"""The vector core equals the PettingZoo env, mission for mission (issue 21).

Each case steps a :class:`~channel_env.vector.VectorChannelEnv` with seeded random legal actions
(time limits short, so missions end and reset themselves within a few dozen steps), then replays every
mission ``b`` on its own ``channel_search_v0`` env reset with ``seed + b`` (and ``reset()`` after each
ended episode) with the same actions, and compares step by step: observations (atol 1e-5), masks,
rewards, terminations, truncations, mission times, ``found`` / ``valid``, the declared channel and the
episode statistics. Over the cases: built-in, random and loaded maps, 1-4 vehicles, faults on and off,
both fusions of ``cell_kalman``; well over 100 missions in all (counted and asserted).
"""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from channel_env.channel_search import ChannelSearchEnv
from channel_env.vector import VectorChannelEnv

BASE = {"estimator": "cell_kalman", "max_time_s": 160.0}
FAULTS = {"sonar_dropout_prob": 0.1, "sonar_outlier_prob": 0.05, "sonar_outlier_ft": 15.0, "drop_prob": 0.3,
          "latency_s": 3.0, "comms_range_m": 150.0, "failure_rate_per_h": 20.0,
          "vehicle_failures": {"usv_0": 60.0}, "map_period_s": 20.0}


def _loaded_map():
    """A small loaded depth grid (ft, positive down): a deep channel down column 2 of a 9 x 6 grid."""
    depth = np.full((9, 6), 12.0)
    depth[:, 2] = 26.0
    depth[4, 3:] = 24.0
    return channel_env.load_bathymetry(depth, cell_size_m=20.0, threshold_ft=20.0)


CASES = [
    # (id, config, num_envs, steps, at least this many missions compared)
    ("straight-1", {"scenario": "test-straight", "n_vehicles": 1}, 6, 60, 22),
    ("straight-2", {"scenario": "test-straight", "n_vehicles": 2}, 6, 50, 12),
    ("straight-3-faults", {"scenario": "test-straight", "n_vehicles": 3, **FAULTS}, 4, 50, 8),
    ("straight-4-faults-mdkc", {"scenario": "test-straight", "n_vehicles": 4, "fusion": "mdkc",
                                **FAULTS, "vehicle_failures": {"usv_2": 30.0}}, 3, 40, 5),
    ("paper-3", {"scenario": "paper-3", "n_vehicles": 3, "max_time_s": 100.0}, 3, 30, 5),
    ("paper-1-4-faults", {"scenario": "paper-1", "n_vehicles": 4, "max_time_s": 120.0, **FAULTS,
                          "link_blackouts": [[20.0, 60.0]], "comms_range_schedule": [[50.0, 40.0]],
                          "sonar_bias_ft": {"usv_1": 0.5}, "nav_jitter_std_m": 2.0}, 3, 30, 6),
    ("random-2", {"scenario": "random", "n_vehicles": 2, "max_time_s": 100.0}, 4, 24, 6),
    ("random-3-faults", {"scenario": "random", "n_vehicles": 3, "max_time_s": 100.0, **FAULTS,
                         "actuation_noise": True}, 4, 24, 6),
    ("loaded-1", {"scenario": "loaded", "n_vehicles": 1, "max_time_s": 200.0}, 4, 60, 11),
    ("loaded-2-faults", {"scenario": "loaded", "n_vehicles": 2, "max_time_s": 200.0, **FAULTS}, 4, 60, 19),
]


def _config(cfg):
    cfg = {**BASE, **cfg}
    if cfg["scenario"] == "loaded":
        cfg["scenario"] = _loaded_map()
    return cfg


def _compare_obs(ref_obs, vec_obs, b, agents):
    for i, a in enumerate(agents):
        if a in ref_obs:
            np.testing.assert_allclose(vec_obs["observation"][b, i], ref_obs[a]["observation"], atol=1e-5, rtol=0)
            np.testing.assert_array_equal(vec_obs["action_mask"][b, i], ref_obs[a]["action_mask"])
        else:
            assert not vec_obs["observation"][b, i].any()
            np.testing.assert_array_equal(vec_obs["action_mask"][b, i], [0, 1, 0])


def run_case(cfg, B, steps, seed):
    """Step the vector env, replay each mission on the PettingZoo env; returns the missions compared."""
    venv = VectorChannelEnv(B, **cfg)
    rng = np.random.default_rng(seed)
    obs, infos = venv.reset(seed=seed)
    history = [(obs, infos, None, None)]
    for _ in range(steps):
        actions = venv.sample_actions(obs["action_mask"], rng)
        obs, rew, term, trunc, infos = venv.step(actions)
        history.append((obs, infos, actions, (rew, term, trunc)))
    agents = venv.possible_agents
    missions = 0
    n_alive = np.stack([h[1]["n_alive"] for h in history[1:]])
    partial = int(((n_alive > 0) & (n_alive < len(agents))).sum())  # steps with some vehicle failed
    for b in range(B):
        ref = ChannelSearchEnv(**cfg)
        ref_obs, ref_inf = ref.reset(seed=seed + b)
        missions += 1
        _compare_obs(ref_obs, history[0][0], b, agents)
        ret, length = 0.0, 0
        for k in range(1, steps + 1):
            vobs, vinf, actions, (vrew, vterm, vtrunc) = history[k]
            live = list(ref.agents)
            ref_obs, r, te, tr, ref_inf = ref.step({a: int(actions[b, agents.index(a)]) for a in live})
            for i, a in enumerate(agents):
                assert vrew[b, i] == np.float32(r.get(a, 0.0))
                assert vterm[b, i] == te.get(a, False) and vtrunc[b, i] == tr.get(a, False)
            ret += next(iter(r.values()))
            length += 1
            ended = not ref.agents
            seen_obs = vinf["final_obs"] if ended else vobs
            seen_inf = vinf["final_info"] if ended else vinf
            _compare_obs(ref_obs, seen_obs, b, agents)
            a0 = next(iter(ref_inf.values()))
            assert seen_inf["mission_time_s"][b] == a0["mission_time_s"]
            assert seen_inf["dt_s"][b] == a0["dt_s"]
            assert seen_inf["found"][b] == a0["found"] and seen_inf["valid"][b] == a0["valid"]
            for i, a in enumerate(agents):
                if a in ref_inf:
                    assert seen_inf["needs_action"][b, i] == ref_inf[a]["needs_action"]
                    assert seen_inf["distance_m"][b, i] == ref_inf[a]["distance_m"]
                    assert seen_inf["messages"][b, i] == ref_inf[a]["messages"]
                assert seen_inf["alive"][b, i] == (a in ref.agents)
            if ended:
                assert vinf["_final_obs"][b] and vinf["_episode"][b]
                np.testing.assert_array_equal(vinf["final_channel"][b], ref.channel)
                assert vinf["episode"]["r"][b] == pytest.approx(ret, abs=1e-9)
                assert vinf["episode"]["l"][b] == length
                assert vinf["episode"]["t"][b] == a0["mission_time_s"]
                ret, length = 0.0, 0
                ref_obs, ref_inf = ref.reset()
                missions += 1
                _compare_obs(ref_obs, vobs, b, agents)
                assert vinf["mission_time_s"][b] == 0.0 and vinf["alive"][b].all()
            else:
                assert "_final_obs" not in vinf or not vinf["_final_obs"][b]
                np.testing.assert_array_equal(venv.channel(b), ref.channel)
    return missions, partial


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_vector_missions_equal_the_pettingzoo_env(case):
    name, cfg, B, steps, at_least = case
    n, partial = run_case(_config(cfg), B, steps, seed=11 * len(name))
    assert n >= at_least > B  # missions ended and reset themselves within the steps, as many as counted below
    if cfg.get("vehicle_failures") and cfg["n_vehicles"] > 1:
        assert partial > 0  # a vehicle failed while its mission went on: the masked rows were compared


def test_the_cases_compare_at_least_100_missions():
    # Each case asserts its own count, so the total holds however the cases are split across workers.
    assert sum(c[4] for c in CASES) >= 100
