"""Extension points: registered policies (every one runs; one registered at run time reaches the
benchmark's worker processes) and built-in maps (one registration)."""

from __future__ import annotations

import numpy as np
import pytest

import agents
from agents.base import VehiclePolicy
from baselines.execute import ResultStore, execute
from baselines.protocol import build_runs


class AheadFirstPolicy(VehiclePolicy):
    """Ahead when legal, else the first legal move: a policy the registry does not ship."""

    name = "ahead_first"

    def act(self, obs, t):
        mask = obs["action_mask"]
        return 1 if mask[1] else int(np.flatnonzero(mask)[0])


def test_a_policy_registered_at_run_time_reaches_spawned_workers(tmp_path, monkeypatch):
    monkeypatch.setattr(agents, "_SPECS", dict(agents._SPECS))
    agents.register("ahead_first", AheadFirstPolicy)
    assert agents.policy_spec("ahead_first").endswith("test_extension_points:AheadFirstPolicy")
    runs = build_runs("quick", scenarios=["test-straight"], policies=["ahead_first"], vehicles=[1, 2], runs=1)
    env = {"estimator": "cell_kalman", "max_time_s": 300}
    res = execute(runs, env, tmp_path / "pool", workers=2, progress=False)  # spawned: they import the spec
    assert res["ran"] == 2 and res["failed"] == 0
    execute(runs, env, tmp_path / "here", workers=1, progress=False)
    rows = {tuple(r[k] for k in ("vehicles", "mission_time_s", "found")) for r in ResultStore(tmp_path / "pool").read_rows()}
    here = {tuple(r[k] for k in ("vehicles", "mission_time_s", "found")) for r in ResultStore(tmp_path / "here").read_rows()}
    assert rows == here and len(rows) == 2
    assert {r["policy"] for r in ResultStore(tmp_path / "pool").read_rows()} == {"ahead_first"}


def test_a_built_in_map_is_one_registration(monkeypatch):
    import channel_env
    import channel_env.maps as maps
    from agents.runner import run_episode

    monkeypatch.setattr(maps, "_BUILDERS", dict(maps._BUILDERS))
    calls = []

    def lake(tiling):
        calls.append(tiling)
        d = np.full((10, 6), 9.0)
        d[:, 2] = 24.0
        return channel_env.Bathymetry(d, cell_size_m=20.0, name="test-lake")

    maps.register_scenario("test-lake", lake)
    assert maps.scenarios()[-2:] == ["test-lake", "random"]
    b = maps.make_scenario("test-lake")
    assert maps.make_scenario("test-lake") is b and calls == ["aligned"]  # cached like the others
    env = channel_env.parallel_env(scenario="test-lake", n_vehicles=2, estimator="cell_kalman")
    res = run_episode(env, "pbacs", seed=0)
    assert res.found and res.valid and {c for _, c in res.channel} == {2}
    maps.register_scenario("test-lake-hidden", lake, listed=False)
    assert "test-lake-hidden" not in maps.scenarios() and maps.make_scenario("test-lake-hidden").shape == (10, 6)
    with pytest.raises(ValueError, match="reserved"):
        maps.register_scenario("random:3", lake)
    with pytest.raises(TypeError, match="callable"):
        maps.register_scenario("x", 3)


@pytest.mark.parametrize("policy", sorted(agents.POLICIES))
def test_every_registered_policy_runs_a_legal_repeatable_mission(policy):
    # run_episode raises on a masked move; the same seed must give the same mission
    import dataclasses

    import channel_env
    from agents.runner import run_episode

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman",
                                   max_time_s=1500.0)
    r1, r2 = run_episode(env, policy, seed=3), run_episode(env, policy, seed=3)
    assert r1.steps > 5 and (r1.found or r1.timed_out)
    same = {f.name for f in dataclasses.fields(r1)} - {"wall_s"}
    assert all(getattr(r1, k) == getattr(r2, k) for k in same)
