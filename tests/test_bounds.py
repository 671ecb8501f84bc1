"""baselines.bounds: bound_s (no team finishes earlier) and oracle_s (a feasible plan of a team that
knows the truth), their results.csv columns and the report's reading of older files."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import channel_env
from baselines.bounds import (
    channel_goal_cells,
    epoch_with_data_of,
    fill_rows,
    first_epoch_at_or_after,
    goal_entry_cells,
    mission_bounds,
    oracle_plan,
)
from baselines.execute import COLUMNS, LEGACY_COLUMNS, ResultStore, run_one
from tests.conftest import simulator

SQ2 = math.sqrt(2.0)


def _reset(scenario, n, poses=None, **env):
    e = channel_env.parallel_env(scenario=scenario, n_vehicles=n, **env)
    opts = {"start_poses": poses} if poses else None
    obs, infos = e.reset(seed=0, options=opts)
    return e, obs, infos


def _drive(e, obs, infos, actions):
    """Drive each vehicle through its planned actions, then straight on (or its first legal move)."""
    q = {f"usv_{i}": list(a) for i, a in actions.items()}
    while e.agents:
        acts = {}
        for a in e.agents:
            mask = obs[a]["action_mask"]
            if infos[a]["needs_action"] and q[a]:
                acts[a] = q[a].pop(0)
                assert mask[acts[a]], f"{a}: planned action {acts[a]} is not legal"
            else:
                acts[a] = int(np.flatnonzero(mask)[len(np.flatnonzero(mask)) // 2])
        obs, _, _, _, infos = e.step(acts)
    return infos["usv_0"]


def test_epoch_rounding_follows_the_fusion_schedules():
    mdkc3 = {"kind": "mdkc", "period": 40.0, "gap": 3.0, "n_it": 3, "j_min": 2, "latency": 0.0}
    assert first_epoch_at_or_after(300.0, mdkc3) == 326.0        # 8 x 40 + 2 x 3
    assert first_epoch_at_or_after(326.0, mdkc3) == 326.0
    assert first_epoch_at_or_after(1.0, mdkc3) == 46.0            # the first round is at 40 s
    lossy = dict(mdkc3, j_min=0)                                  # a round may end after one iteration
    assert first_epoch_at_or_after(300.0, lossy) == 320.0
    assert first_epoch_at_or_after(321.0, lossy) == 323.0
    assert epoch_with_data_of(300.0, mdkc3) == 326.0              # the round starting at 320 s
    assert epoch_with_data_of(321.0, mdkc3) == 366.0              # its estimate was taken at 320 s
    share = {"kind": "share", "period": 40.0, "share": 40.0, "n": 3, "latency": 0.0}
    assert first_epoch_at_or_after(81.0, share) == 120.0
    assert epoch_with_data_of(80.0, share) == 80.0
    assert epoch_with_data_of(80.0, dict(share, share=30.0)) == 120.0   # shared at 90 s


def test_bound_and_oracle_on_a_straight_channel_by_hand():
    # test-straight: 15 x 10 cells of 20 m, the channel is columns 7-8 from row 0 to row 14.
    e, *_ = _reset("test-straight", 1, poses=[(0, 4, 4)])
    m = simulator(e)
    goal = channel_goal_cells(m.bathy, m.threshold_ft)
    assert sorted(map(tuple, np.argwhere(goal))) == [(14, 7), (14, 8)]
    # eleven straight moves and three diagonal ones to column 7, the last one diagonal into the goal
    # cell, which the vehicle enters halfway through that move
    assert goal_entry_cells(m) == pytest.approx(11 + 2.5 * SQ2)
    b = mission_bounds(m)
    v = 2.4
    assert b["L_m"] == pytest.approx(14 * 20.0)
    assert b["D_m"] == pytest.approx((11 + 2.5 * SQ2) * 20.0)
    assert b["bound_s"] == 160.0                                  # D / v = 121.1 s -> the 160 s epoch
    # alone, the vehicle must first reach the channel's start cell (0, 7): a loop back up
    assert b["oracle_travel_s"] > (14 + 3) * 20.0 / v
    assert b["oracle_s"] >= b["bound_s"]
    e.close()
    e, *_ = _reset("test-straight", 1, poses=[(0, 4, 4)], nav_jitter_std_m=2.0)
    assert goal_entry_cells(simulator(e)) == pytest.approx(11 + 2.5 * SQ2 - 4 * 2.0 / 20.0)
    e.close()
    e, *_ = _reset("test-straight", 2, poses=[(0, 7, 4), (0, 8, 4)])
    b = mission_bounds(simulator(e))
    # on the channel from the start: 14 cells straight down, 116.7 s; L / (2 v) = 58.3 s
    assert b["D_m"] == pytest.approx(13.5 * 20.0)
    assert b["bound_s"] == 123.0                                  # 112.5 s -> 120 s + 1 iteration of 3 s
    assert b["oracle_travel_s"] == pytest.approx(14 * 20.0 / v)
    assert b["oracle_s"] == 123.0
    e.close()
    e, *_ = _reset("test-straight", 2, poses=[(0, 7, 4), (0, 8, 4)], drop_prob=0.3)
    assert mission_bounds(simulator(e))["bound_s"] == 120.0   # a round may end after one iteration
    e.close()


@pytest.mark.parametrize(("scenario", "n", "env"), [
    ("paper-1", 3, {}),                                           # the paper's setting, exact GP + MDKC
    ("test-straight", 2, {"estimator": "cell_kalman", "move_model": ["heading", "waypoint"]}),
    ("paper-6", 1, {"estimator": "cell_kalman"}),
])
def test_the_oracle_plan_finds_the_channel_by_oracle_s(scenario, n, env):
    e, obs, infos = _reset(scenario, n, **env)
    m = simulator(e)
    b = mission_bounds(m)
    plan = oracle_plan(m)
    assert plan["time_cells"] * m.bathy.cell_size_m / m.cfg["speed_mps"] == pytest.approx(b["oracle_travel_s"])
    covered = sorted(c for _, a, z in plan["pieces"] for c in range(a, z + 1))
    assert covered == list(range(len(m.bathy.true_channel(m.threshold_ft))))
    info = _drive(e, obs, infos, plan["actions"])
    e.close()
    assert info["found"] and info["valid"]
    assert b["bound_s"] <= info["mission_time_s"] <= b["oracle_s"]


def test_bound_s_is_below_every_mission_and_the_row_has_both_columns():
    for policy, n in (("lawnmower", 1), ("pursuit", 2), ("pbacs", 3)):
        task = {"scenario": "test-straight", "policy": policy, "vehicles": n, "run": 0, "seed": 3,
                "env": {"estimator": "cell_kalman"}, "options": {}}
        row, _ = run_one(task)
        assert set(COLUMNS) <= set(row)
        assert row["found"] and not row["timed_out"]
        assert math.isfinite(row["bound_s"]) and math.isfinite(row["oracle_s"])
        assert row["lower_bound_s"] <= row["bound_s"] <= row["mission_time_s"], (policy, n)
        assert row["bound_s"] <= row["oracle_s"]


def test_a_results_csv_without_the_columns_is_read_filled_and_upgraded(tmp_path):
    rows = []
    for n in (1, 2):
        task = {"scenario": "test-straight", "policy": "lawnmower", "vehicles": n, "run": 0, "seed": 5,
                "env": {"estimator": "cell_kalman"}, "options": {}}
        rows.append(run_one(task)[0])
    with open(tmp_path / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(LEGACY_COLUMNS)
        w.writerows([repr(r[c]) if isinstance(r[c], float) else str(r[c]) for c in LEGACY_COLUMNS] for r in rows)
    (tmp_path / "config.json").write_text(json.dumps({"env": {"estimator": "cell_kalman"}, "settings": "default"}))
    store = ResultStore(tmp_path)
    old = store.read_rows()
    assert len(old) == 2 and all(math.isnan(r["bound_s"]) and math.isnan(r["oracle_s"]) for r in old)
    cfg = json.loads((tmp_path / "config.json").read_text())
    filled = fill_rows([dict(r) for r in old], cfg, tmp_path / "bounds.json")
    for got, want in zip(filled, rows):
        assert got["bound_s"] == want["bound_s"] and got["oracle_s"] == want["oracle_s"]
    cache = json.loads((tmp_path / "bounds.json").read_text())
    assert len(cache) == 2
    (tmp_path / "bounds.json").write_text(json.dumps({k: [1.0, 2.0] for k in cache}))  # the cache is read
    assert [(r["bound_s"], r["oracle_s"]) for r in fill_rows([dict(r) for r in old], cfg, tmp_path / "bounds.json")] \
        == [(1.0, 2.0)] * 2
    store.open()  # resuming into the old file rewrites it with the new columns
    store.close()
    with open(tmp_path / "results.csv", newline="") as f:
        assert tuple(csv.DictReader(f).fieldnames) == COLUMNS
    again = ResultStore(tmp_path).read_rows()
    assert [r["mission_time_s"] for r in again] == [r["mission_time_s"] for r in rows]
    # an unknown scenario keeps NaN (the report shows n/a)
    odd = dict(again[0], scenario="no-such-map", bound_s=math.nan, oracle_s=math.nan)
    assert math.isnan(fill_rows([odd], {})[0]["bound_s"])


def test_a_folder_whose_env_lacks_an_option_takes_it_from_its_full_env_config():
    # folders written before config.json's "env" held every option given (paper-fast_gpr-sample: its
    # estimator only in env_config) get their bounds under the env they ran, not the default one
    from baselines.bounds import _recorded_env

    cfg = {"env": {"estimator_options": {"thin_radius_m": 5.0}},
           "env_config": {"estimator": "fast_gpr", "estimator_options": {"thin_radius_m": 5.0},
                          "summary": 16, "link_blackouts": [], "max_time_s": 8000.0}}
    assert _recorded_env(cfg) == {"estimator": "fast_gpr", "estimator_options": {"thin_radius_m": 5.0}}
    assert _recorded_env({"env": {"drop_prob": 0.3}}) == {"drop_prob": 0.3}


def test_a_cache_holding_a_map_without_channel_is_saved_again(tmp_path, monkeypatch):
    # bounds.json keeps NaN (a map without a true channel) as null; adding a row later re-saves the
    # whole cache, nulls included (it raised TypeError on the null once)
    import json

    import baselines.bounds as bounds

    values = {"random": (math.nan, math.nan)}
    monkeypatch.setattr(bounds, "env_bounds", lambda scen, n, env, seed: dict(
        zip(("bound_s", "oracle_s"), values["random"] if seed == 1 else (400.0, 450.0))))
    row = {"scenario": "random", "policy": "pursuit", "vehicles": 3, "seed": 1,
           "bound_s": math.nan, "oracle_s": math.nan}
    cache = tmp_path / "bounds.json"
    assert math.isnan(fill_rows([dict(row)], {}, cache)[0]["bound_s"])
    assert list(json.loads(cache.read_text()).values()) == [[None, None]]
    out = fill_rows([dict(row), dict(row, seed=2)], {}, cache)
    assert math.isnan(out[0]["bound_s"]) and out[1]["bound_s"] == 400.0
    assert sorted(json.loads(cache.read_text()).values(), key=str) == [[400.0, 450.0], [None, None]]
