"""``channel-bench --sweep`` (baselines.sweep): parsing, the per-value folders and the sweep report."""

from __future__ import annotations

import csv
import json

import pytest

from baselines import benchmark
from baselines.sweep import FAULT_SWEEPS, folder, label, parse_sweeps


def test_parse_sweeps_and_the_faults_preset():
    assert parse_sweeps([["drop_prob", "0", "0.25"]]) == [("drop_prob", [0, 0.25])]
    got = parse_sweeps([["vehicle_failures", "None", '{"usv_1": 300}']])
    assert got == [("vehicle_failures", [None, {"usv_1": 300}])]
    assert [k for k, _ in parse_sweeps([["faults"]])] == [k for k, _ in FAULT_SWEEPS]
    assert label({"usv_1": 300.0}) == "usv_1@300" and label(None) == "none" and label(0.5) == "0.5"


@pytest.mark.parametrize("item, match", [(["drop_prob"], "at least one value"), (["drop_prob", "2"], "drop_prob"),
                                         (["n_vehicles", "2"], "run list"), (["bogus_key", "1"], "unknown config")])
def test_bad_sweeps_are_named(item, match):
    with pytest.raises(ValueError, match=match):
        parse_sweeps([item])


def test_cli_rejects_a_bad_sweep_and_a_clash_with_env(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--sweep", "drop_prob", "1.5", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "drop_prob" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--sweep", "drop_prob", "0", "--env", "drop_prob=0.1", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "both set it" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_sweep_runs_each_value_into_its_folder_and_reports(tmp_path):
    out = tmp_path / "sw"
    argv = ["--scenarios", "test-straight", "--policies", "lawnmower", "--vehicles", "2", "--runs", "1",
            "--env", "estimator=cell_kalman", "--env", "max_time_s=1500", "--workers", "1", "--no-progress",
            "--no-profile", "--sweep", "vehicle_failures", "None", '{"usv_1": 20}', "--out", str(out)]
    assert benchmark.main(argv) == 0
    base = {"estimator": "cell_kalman", "max_time_s": 1500}
    # None changes nothing: it runs in baseline/ (shared by every sweep), the other value in its folder
    assert folder(str(out), "vehicle_failures", None, base).endswith("baseline")
    for v in (None, {"usv_1": 20}):
        d = folder(str(out), "vehicle_failures", v, base)
        cfg = json.load(open(f"{d}/config.json"))
        assert cfg["env"].get("vehicle_failures") == v  # each folder records its value
        assert (tmp_path / "sw" / d.rsplit("/", 1)[1] / "report.md").exists()
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["value"] for r in rows] == ["none", "usv_1@20"]
    assert all(r["runs"] == "1" for r in rows)
    md = (out / "sweep.md").read_text()
    assert "## vehicle_failures" in md and "estimator" in md and (out / "sweep_vehicle_failures.png").exists()
    # rerunning resumes: nothing left to run, the same rows
    assert benchmark.main(argv) == 0
    assert list(csv.DictReader(open(out / "sweep.csv")))[0]["success"] == rows[0]["success"]


def _time(d):
    rows = list(csv.DictReader(open(d / "results.csv")))
    assert len(rows) == 1
    return float(rows[0]["mission_time_s"])


def test_a_sweep_runs_under_faithful_settings_and_policy_options(tmp_path):
    """Every sweep value runs with the same --faithful and --option values as a plain run: the lawnmower's
    time under a sweep equals the plain run's with those flags, and differs from the default run's."""
    common = ["--scenarios", "test-straight", "--policies", "lawnmower", "--vehicles", "1", "--runs", "1",
              "--env", "estimator=cell_kalman", "--env", "max_time_s=3000", "--workers", "1", "--no-progress",
              "--no-profile"]
    flags = ["--faithful", "--option", "lawnmower.first_heading=0"]  # each changes the time here
    assert benchmark.main([*common, "--out", str(tmp_path / "default")]) == 0
    assert benchmark.main([*common, *flags, "--out", str(tmp_path / "plain")]) == 0
    assert benchmark.main([*common, *flags, "--sweep", "drop_prob", "0", "--out", str(tmp_path / "sw")]) == 0
    swept = tmp_path / "sw" / "baseline"
    assert _time(swept) == _time(tmp_path / "plain") != _time(tmp_path / "default")
    cfg = json.load(open(swept / "config.json"))
    assert cfg["settings"] == "faithful" and cfg["options"] == {"lawnmower": {"first_heading": 0}}
