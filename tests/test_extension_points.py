"""Extension points: a policy registered at run time runs in the benchmark's worker processes."""

from __future__ import annotations

import numpy as np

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
