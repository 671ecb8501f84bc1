"""A restarted bridge resumes where it stopped (issue 24): the policy's memory
(:meth:`agents.base.VehiclePolicy.state_dict`, written into the mission log), the last map epoch, and
a fusion schedule that skips rounds missed by a period or more instead of replaying them."""

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pytest
from bridge_fixtures import T0, FakeClient, _mission, column_channel_mission

from agents import POLICIES, policy_state
from agents.team import make_team
from bridge.backseat import Backseat
from bridge.fleet import run_fleet
from bridge.mission_file import load_mission
from bridge.safety import read_log

SCRIPTED = ("pbacs", "pursuit", "ucb", "mvi", "lawnmower", "random")


# ----------------------------------------------------------------------------- policy state
def _episode(policy, swap_at=None, steps=60):
    """Actions of a 3-vehicle mission on test-straight; at step ``swap_at`` every policy is replaced by
    a fresh one (a fresh generator too) loaded from its JSON state, whose own state is then the same
    (and, for the MDPs, so are the cell rewards: UCB's grow with its planning round)."""
    import channel_env

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=3, estimator="cell_kalman")
    obs, infos = env.reset(seed=3)
    team = make_team(env, POLICIES[policy], np.random.SeedSequence([3, 0x5EED]))
    out = []
    for k in range(steps):
        if not env.agents:
            break
        if k == swap_at:
            for a, p in team.policies.items():
                state = json.loads(json.dumps(p.state_dict(), allow_nan=False))
                q = type(p)(dataclasses.replace(p.ctx, rng=np.random.default_rng(12345)))
                q.load_state_dict(state)
                assert q.state_dict() == p.state_dict()
                if hasattr(p, "cell_rewards"):
                    assert np.array_equal(q.cell_rewards(), p.cell_rewards())
                team.policies[a] = q
        acts = team.actions(obs, infos, env.unwrapped.mission_time_s)
        out.append(acts)
        obs, _, _, _, infos = env.step(acts)
    return out, env.unwrapped.mission_time_s


@pytest.mark.parametrize("policy", SCRIPTED)
def test_a_policy_loaded_from_its_json_state_acts_as_the_one_it_replaces(policy):
    fresh, t_fresh = _episode(policy)
    swapped, t_swapped = _episode(policy, swap_at=10)
    assert len(fresh) > 30 and swapped == fresh and t_swapped == t_fresh


def test_a_learned_policy_resumes_its_generator():
    pytest.importorskip("torch", reason="a learned policy needs torch (the rl extra)")
    import channel_env
    from agents.learned import load_vehicle_policy

    model = Path(__file__).resolve().parents[1] / "baselines" / "models" / "maskable_ppo_channel.zip"
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman")
    obs, _ = env.reset(seed=0)
    ctx = make_team(env, POLICIES["random"], np.random.SeedSequence(0)).policies["usv_0"].ctx
    p = load_vehicle_policy("maskable_ppo", model, ctx, temperature=2.0)     # sampled moves: the rng matters
    for _ in range(3):
        p.act(obs["usv_0"], 0.0)
    state = json.loads(json.dumps(p.state_dict()))
    q = load_vehicle_policy("maskable_ppo", model, dataclasses.replace(ctx, rng=np.random.default_rng(9)),
                            temperature=2.0)
    q.load_state_dict(state)
    assert [q.act(obs["usv_0"], 0.0) for _ in range(12)] == [p.act(obs["usv_0"], 0.0) for _ in range(12)]


def test_a_policy_state_is_checked_and_plain_json():
    import channel_env

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman")
    env.reset(seed=0)
    team = make_team(env, POLICIES["pbacs"], np.random.SeedSequence(0))
    p = team.policies["usv_0"]
    s = p.state_dict()
    json.dumps(s, allow_nan=False)                     # _next_round_t is inf: tagged, not Infinity
    assert s["policy"] == "pbacs" and s["attrs"]["_next_round_t"] == {"~f": "inf"}
    ucb = make_team(env, POLICIES["ucb"], np.random.SeedSequence(0)).policies["usv_0"]
    with pytest.raises(policy_state.PolicyStateError, match="'pbacs' policy state cannot be loaded into policy 'ucb'"):
        ucb.load_state_dict(s)
    bad = json.loads(json.dumps(s))
    bad["attrs"]["surprise"] = 1
    with pytest.raises(policy_state.PolicyStateError, match="unknown \\['surprise'\\]"):
        p.load_state_dict(bad)
    with pytest.raises(policy_state.PolicyStateError, match="dtype"):
        policy_state.decode({"~a": [1], "dtype": "object", "shape": [1]})
    x = {(1, 2): {3, 4}, "a": [np.int64(5), (6.0, float("-inf"))], "b": np.arange(4, dtype=np.uint16).reshape(2, 2)}
    y = policy_state.decode(json.loads(json.dumps(policy_state.encode(x), allow_nan=False)))
    assert y[(1, 2)] == {3, 4} and y["a"] == [5, (6.0, float("-inf"))] and y["b"].dtype == np.uint16
    assert (y["b"] == x["b"]).all()


# ----------------------------------------------------------------------------- closed loop
def _pbacs_mission(tmp_path) -> Path:
    """Two PBACS vehicles on a 12 x 8 map, a channel down column 6. A restart at 60 s without the
    policy's state used to end at 380 s against 200 s (the vehicle swept again)."""
    return column_channel_mission(tmp_path, "small", (12, 8), 6, "pbacs", (-40.0, 60.0))


def test_a_pbacs_bridge_killed_mid_leg_resumes_its_policy_and_ends_like_a_fresh_mission(tmp_path):
    # Lockstep (reproducible); the Herons stamp NAV_* apart (run_fleet's default). The restart happens
    # between cells (run_fleet's rule: started, not at its target).
    m = load_mission(_pbacs_mission(tmp_path))
    fresh = run_fleet(m, time_warp=10.0, wall_budget_s=120.0, log_dir=tmp_path / "a", lockstep=True)
    r = run_fleet(m, time_warp=10.0, wall_budget_s=120.0, log_dir=tmp_path / "b", lockstep=True,
                  restarts={"abe": 60.0})
    assert fresh.errors == [] and r.errors == [] and fresh.found and fresh.valid
    (rs,) = r.restarts
    assert rs["vehicle"] == "abe" and rs["before"]["t"] >= 60.0
    assert rs["after"]["soundings"] == rs["before"]["soundings"] > 0
    assert rs["after"]["target"] == rs["before"]["target"] and rs["after"]["decisions"] == rs["before"]["decisions"]
    assert r.found and r.valid and r.channel == fresh.channel
    assert abs(r.mission_time_s - fresh.mission_time_s) <= m.cfg["onboard"]["map_period_s"] + 1.0
    recs = read_log(r.logs["abe"])["records"]
    kinds = [x["k"] for x in recs]
    assert kinds.count("start") == 1
    (resume,) = [x for x in recs if x["k"] == "resume" and "soundings" in x]
    assert resume["policy_state"] and resume["version"] >= 1      # the policy's memory and the last epoch
    assert kinds.index("resume") > kinds.index("epoch")


# ----------------------------------------------------------------------------- missed rounds
@pytest.mark.parametrize("estimator", ["exact_gp", "cell_kalman"])
def test_a_start_time_far_in_the_past_skips_the_missed_rounds_and_runs_one(tmp_path, estimator, caplog):
    # 10^4 s late: 250 rounds of 40 s were missed. Replayed one after another they would each send a
    # stale message (MDKC: 3 iterations a round with 3 vehicles); skipped, the first step sends one.
    c = FakeClient(t=T0 + 1e4)
    b = Backseat(_mission(tmp_path, {("mission", "max_time_s"): 2e4, ("onboard", "estimator"): estimator}), "abe",
                 client=c)
    b.start()
    f = b.onboard.fusion
    with caplog.at_level(logging.WARNING, logger="bridge.backseat"):
        b.step()
    assert b.now() == pytest.approx(1e4)
    assert b.onboard.rounds_skipped == 249 and b.onboard.next_event_time() >= 1e4 - 1e-6
    mdkc = estimator == "exact_gp"                      # cell_kalman shares soundings: none queued, none sent
    assert b.radio.counts["messages_sent"] == (1 if mdkc else 0)    # round 250's first iteration
    c.t += 10.0
    b.step()
    assert f.stats["epochs"] == 1 and b.onboard.view.version == 1 and b.onboard.rounds_skipped == 249
    assert b.radio.counts["messages_sent"] == (3 if mdkc else 0)    # its 3 iterations (3 vehicles), no more
    (warn,) = [r for r in caplog.records if "skipped" in r.getMessage()]
    assert "skipped 249 fusion round(s)" in warn.getMessage()
    (rec,) = [x for x in read_log(b.log_path)["records"] if x["k"] == "skipped"]
    assert rec["rounds"] == 249


def test_rounds_late_by_less_than_a_period_still_run(tmp_path):
    c = FakeClient(t=T0 + 70.0)                          # round 1 (40 s) 30 s late
    b = Backseat(_mission(tmp_path), "abe", client=c)
    b.start()
    b.step()
    assert b.onboard.rounds_skipped == 0 and b.radio.counts["messages_sent"] >= 1


def test_simulate_restart_arguments_are_checked(capsys):
    from bridge import cli

    ex = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"
    assert cli.main(["--simulate", str(ex), "--restart", "abe=100"]) == 2
    assert "--restart needs --lockstep" in capsys.readouterr().err
    assert cli.main(["--simulate", str(ex), "--lockstep", "--restart", "zed=1"]) == 2
    assert "not in fleet.names" in capsys.readouterr().err
    assert cli.main(["--simulate", str(ex), "--lockstep", "--restart", "abe"]) == 2
    assert "NAME=SECONDS" in capsys.readouterr().err
