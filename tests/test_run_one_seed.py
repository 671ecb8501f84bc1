"""``baselines.execute.run_one`` runs the mission with the seed its row records (``task["seed"]``), not
the run number: a row must be reproducible from its own fields (issue 23: ``seed=task["run"]`` went
unnoticed)."""

from __future__ import annotations

import channel_env
from agents.runner import run_episode
from baselines.execute import run_one

ENV = {"estimator": "cell_kalman", "max_time_s": 1500.0, "drop_prob": 0.5}  # seeded drops: the seed matters
SAME = ("found", "valid", "mission_time_s", "distance_m", "messages", "bytes")


def _task(run: int, seed: int) -> dict:
    return {"scenario": "test-straight", "policy": "ucb", "vehicles": 2, "run": run, "seed": seed,
            "env": dict(ENV), "options": {}}


def test_the_row_is_the_mission_of_its_seed_whatever_the_run_number():
    a, _ = run_one(_task(0, 11))
    b, _ = run_one(_task(7, 11))
    c, _ = run_one(_task(0, 12))
    assert a["seed"] == b["seed"] == 11 and (a["run"], b["run"]) == (0, 7)
    assert {k: a[k] for k in SAME} == {k: b[k] for k in SAME}  # same seed, other run number: same mission
    assert {k: a[k] for k in SAME} != {k: c[k] for k in SAME}  # the seed matters on this map
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, **ENV)
    res = run_episode(env, "ucb", seed=11)
    assert (res.mission_time_s, res.distance_m, res.messages) == (a["mission_time_s"], a["distance_m"], a["messages"])
