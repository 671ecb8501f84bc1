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
    both = {"random:1", "random:2"}
    pts = curve.curve_points("c", [a, b], 8000.0, both)
    assert [p["agent_steps"] for p in pts] == [0, 100, 150]   # b's first point is a's last model: dropped
    assert pts[0]["mean_mission_time_s"] == pytest.approx((900 + 8000) / 2)   # the clone row is not PPO
    assert (pts[0]["timeouts"], pts[0]["solved"]) == (1, 1)
    assert (pts[1]["false_channels"], pts[1]["solved"]) == (1, 1)
    assert pts[2]["mean_mission_time_s"] == 500.0 and pts[2]["solved"] == 2
    # random:2 without a channel: left out of the mean, solved by not declaring one, its false channel counted
    one = curve.curve_points("c", [a], 8000.0, {"random:1"})
    assert one[0]["mean_mission_time_s"] == 900.0 and one[0]["timeouts"] == 0 and one[0]["solved"] == 2
    assert (one[1]["false_channels"], one[1]["solved"]) == (1, 1)


def test_a_stage_without_evaluation_adds_its_steps_and_keeps_the_next_stages_first_point(tmp_path):
    from baselines.rl.model_file import write_meta

    first = tmp_path / "first"
    first.mkdir()
    import zipfile

    with zipfile.ZipFile(first / "model.zip", "w") as z:
        z.writestr("data", "{}")
    write_meta(first / "model.zip", {"algorithm": "maskable_ppo", "env_config": {}, "train": {"timesteps_done": 60}})
    b = _run(tmp_path, "b", [_row(0, "random:1", 700.0), _row(0, "random:2", 300.0)])
    pts = curve.curve_points("c", [str(first), b], 8000.0, {"random:1", "random:2"})
    assert [p["agent_steps"] for p in pts] == [60]


def test_reference_lines_count_a_timeout_at_the_limit_and_the_unsolved_maps():
    rows = [{"policy": "pbacs", "map": "random:1", "mission_time_s": "100", "timed_out": "False", "found": "True",
             "valid": "True"},
            {"policy": "pbacs", "map": "random:2", "mission_time_s": "7000", "timed_out": "True", "found": "False",
             "valid": "False"},
            {"policy": "pursuit", "map": "random:1", "mission_time_s": "300", "timed_out": "False", "found": "True",
             "valid": "True"}]
    lines = curve.reference_lines(rows, 8000.0, {"random:1", "random:2"})
    assert lines["pbacs"]["mean_mission_time_s"] == 4050.0 and lines["pbacs"]["solved"] == 1
    assert lines["pursuit"]["mean_mission_time_s"] == 300.0 and lines["pursuit"]["timeouts"] == 0


def test_runs_on_other_maps_are_refused(tmp_path):
    a = _run(tmp_path, "a", [_row(0, "random:1", 900.0)])
    b = _run(tmp_path, "b", [_row(0, "random:1", 900.0)], vehicles=2)
    with pytest.raises(SystemExit):
        curve.main([f"x={a}", f"y={b}", "--references", "--out", str(tmp_path / "f.png")])


def test_maps_with_channel_reads_the_truth():
    assert curve.maps_with_channel(["random:4000", "random:4001"]) == {"random:4000"}   # 4001: decoys only
