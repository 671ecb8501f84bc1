"""``benchmarks/rl_ppo_curve.py``: the curve points of chained PPO stages and the reference lines."""

from __future__ import annotations

import csv
import importlib.util
import json
import os

import pytest

_PATH = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "rl_ppo_curve.py")
spec = importlib.util.spec_from_file_location("rl_ppo_curve", _PATH)
curve = importlib.util.module_from_spec(spec)
spec.loader.exec_module(curve)


def _run(tmp_path, name, rows, vehicles=3):
    d = tmp_path / name
    d.mkdir()
    (d / "train_config.json").write_text(json.dumps({"eval_maps": ["random:1", "random:2"], "vehicles": vehicles,
                                                     "env_options": {"estimator": "cell_kalman"}}))
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["timesteps", "stage", "map", "mission_time_s", "timed_out", "found",
                                          "valid"])
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return str(d)


def _row(steps, m, t, timed_out=False, found=True, valid=True, stage="ppo"):
    return {"timesteps": steps, "stage": stage, "map": m, "mission_time_s": t, "timed_out": timed_out,
            "found": found, "valid": valid}


def test_chained_stages_add_up_and_a_timeout_counts_at_the_limit(tmp_path):
    a = _run(tmp_path, "a", [_row(0, "random:1", 500.0, stage="clone"), _row(0, "random:1", 900.0),
                             _row(0, "random:2", 7990.0, timed_out=True, found=False, valid=False),
                             _row(100, "random:1", 700.0), _row(100, "random:2", 300.0, valid=False)])
    b = _run(tmp_path, "b", [_row(0, "random:1", 700.0), _row(0, "random:2", 300.0),
                             _row(50, "random:1", 600.0), _row(50, "random:2", 400.0)])
    pts = curve.curve_points("c", [a, b], max_time_s=8000.0)
    assert [p["agent_steps"] for p in pts] == [0, 100, 150]   # b's first point is a's last model: dropped
    assert pts[0]["mean_mission_time_s"] == pytest.approx((900 + 8000) / 2)   # the clone row is not PPO
    assert (pts[0]["timeouts"], pts[0]["solved"]) == (1, 1)
    assert (pts[1]["false_channels"], pts[1]["solved"]) == (1, 1)
    assert pts[2]["mean_mission_time_s"] == 500.0 and pts[2]["solved"] == 2


def test_a_stage_without_evaluation_adds_its_steps_and_keeps_the_next_stages_first_point(tmp_path):
    from baselines.rl.model_file import write_meta

    first = tmp_path / "first"
    first.mkdir()
    import zipfile

    with zipfile.ZipFile(first / "model.zip", "w") as z:
        z.writestr("data", "{}")
    write_meta(first / "model.zip", {"algorithm": "maskable_ppo", "env_config": {}, "train": {"timesteps_done": 60}})
    b = _run(tmp_path, "b", [_row(0, "random:1", 700.0), _row(0, "random:2", 300.0)])
    pts = curve.curve_points("c", [str(first), b], max_time_s=8000.0)
    assert [p["agent_steps"] for p in pts] == [60]


def test_reference_lines_count_timeouts_at_the_limit_and_unsolved_maps():
    rows = [{"policy": "pbacs", "mission_time_s": "100", "timed_out": "False", "valid": "True"},
            {"policy": "pbacs", "mission_time_s": "7000", "timed_out": "True", "valid": "False"},
            {"policy": "pursuit", "mission_time_s": "300", "timed_out": "False", "valid": "True"}]
    assert curve.reference_lines(rows, 8000.0) == {"pbacs": (4050.0, 1), "pursuit": (300.0, 0)}


def test_runs_on_other_maps_are_refused(tmp_path):
    a = _run(tmp_path, "a", [_row(0, "random:1", 900.0)])
    b = _run(tmp_path, "b", [_row(0, "random:1", 900.0)], vehicles=2)
    with pytest.raises(SystemExit):
        curve.main([f"x={a}", f"y={b}", "--references", "--out", str(tmp_path / "f.png")])
