"""The benchmark's settings (``--faithful``, ``--option``), ``--aligned`` and ``--compare`` (baselines)."""

from __future__ import annotations

import csv
import json

import pytest

from baselines import benchmark
from baselines.execute import task_of
from baselines.protocol import RunSpec, parse_policy_options, policy_settings, with_aligned

BASE = ["--scenarios", "test-straight", "--policies", "lawnmower", "pbacs", "random", "--vehicles", "1", "--runs", "1",
        "--env", "estimator=cell_kalman", "--env", "max_time_s=2500", "--no-progress", "--no-profile",
        "--workers", "1"]


def test_settings_per_policy():
    assert policy_settings("default", "pbacs") == ({}, {})
    assert policy_settings("faithful", "pbacs") == ({"move_model": "waypoint"}, {"follow": "paper"})
    assert policy_settings("faithful", "ucb") == ({"move_model": "heading"}, {})
    # --env and --option win over the settings
    env, opts = policy_settings("faithful", "pbacs", {"move_model": "heading"}, {"pbacs": {"follow": "extended"}})
    assert env == {"move_model": "heading"} and opts == {"follow": "extended"}
    task = task_of(RunSpec("paper-1", "lawnmower", 2, 0, 7), {"estimator": "exact_gp"}, "faithful")
    assert task["env"] == {"move_model": "waypoint", "estimator": "exact_gp"} and task["options"] == {}
    with pytest.raises(ValueError, match="settings"):
        policy_settings("loose", "pbacs")
    assert parse_policy_options(["pbacs.follow=paper", "ucb.var_scale=10000"]) == \
        {"pbacs": {"follow": "paper"}, "ucb": {"var_scale": 10000}}
    with pytest.raises(ValueError, match="POLICY.KEY=VALUE"):
        parse_policy_options(["follow=paper"])


def test_policy_options_are_checked_against_the_run_and_the_policy_before_any_run(tmp_path, capsys):
    from baselines import benchmark
    from baselines.execute import check_options
    from baselines.protocol import check_policy_options

    assert check_policy_options({"pbacs": {"follow": "paper"}}, ["pbacs", "ucb"]) is None
    assert "does not run" in check_policy_options({"pursuit": {"sweep": False}}, ["pbacs"])
    task = {"scenario": "test-straight", "policy": "ucb", "vehicles": 2, "run": 0, "seed": 1,
            "env": {"estimator": "cell_kalman"}, "options": {"delta": 0.2}}
    assert check_options(task) is None                            # an option UCB takes (popped, not a keyword)
    assert "detla" in check_options({**task, "options": {"detla": 0.2}})   # the typo, named
    assert "follow" in check_options({**task, "policy": "pbacs", "options": {"follow": "sideways"}})  # bad value
    for bad, said in (("lawnmower.bogus=1", "bogus"), ("pursuit.sweep=false", "does not run")):
        out = tmp_path / bad
        with pytest.raises(SystemExit) as e:
            benchmark.main(["--scenarios", "test-straight", "--vehicles", "1", "--runs", "1", "--policies",
                            "lawnmower", "--option", bad, "--out", str(out), "--no-progress"])
        assert e.value.code == 2 and said in capsys.readouterr().err
        assert not out.exists()                                   # refused before anything ran or was written


def test_aligned_adds_the_variants_that_exist():
    assert with_aligned(["paper-1", "paper-2", "charles"]) == ["paper-1", "paper-1-aligned", "paper-2", "charles"]


def _times(out):
    with open(out / "results.csv", newline="") as f:
        return {r["policy"]: float(r["mission_time_s"]) for r in csv.DictReader(f)}


def test_faithful_run_beside_the_default_run(tmp_path, capsys):
    d, f = tmp_path / "default", tmp_path / "faithful"
    assert benchmark.main([*BASE, "--out", str(d)]) == 0
    assert benchmark.main([*BASE, "--faithful", "--out", str(f), "--compare", str(d), "--reuse", str(d)]) == 0
    assert "reusing 1 rows" in capsys.readouterr().out  # random's settings are the same; the others' differ
    cfg = json.loads((f / "config.json").read_text())
    assert cfg["reused"]["policies"] == ["random"] and cfg["reused"]["keys"] == [["test-straight", "random", 1, 0]]
    with open(d / "results.csv", newline="") as a, open(f / "results.csv", newline="") as b:
        ra = [r for r in csv.DictReader(a) if r["policy"] == "random"]
        rb = [r for r in csv.DictReader(b) if r["policy"] == "random"]
    assert ra == rb  # copied, wall time included
    assert cfg["settings"] == "faithful" and cfg["policy_settings"]["lawnmower"][0]["move_model"] == "waypoint"
    assert cfg["compare"] == "../default"  # relative to the folder: the pair can move together
    # waypoint legs turn in place: the lawnmower's mission differs from the heading-constrained one
    assert _times(f)["lawnmower"] != _times(d)["lawnmower"]
    md = (f / "report.md").read_text()
    assert "**Settings: `faithful`** (Lawnmower: move_model=waypoint, turn_rate_dps=45.0, observation=mask; PBACS: " \
           "move_model=waypoint, turn_rate_dps=45.0, observation=mask, follow=paper, tie_break=centre; random: " \
           "move_model=heading, observation=mask)" in md
    assert "## Beside `../default` (settings `default`; this run: `faithful`)" in md
    assert "1 rows (random) were copied from `../default`" in md
    assert "| 1 | 0/10 | " in md.split("## Beside")[1]  # Table I: paper / default / faithful
    # resuming the folder with other settings is refused
    capsys.readouterr()
    assert benchmark.main([*BASE, "--out", str(f)]) == 2
    assert "settings" in capsys.readouterr().err
    # another invocation on the same folder (other --policies, no --compare) keeps both
    assert benchmark.main([*BASE[:3], "random", *BASE[6:], "--faithful", "--out", str(f)]) == 0
    cfg = json.loads((f / "config.json").read_text())
    assert set(cfg["policy_settings"]) == {"lawnmower", "pbacs", "random"} and cfg["compare"] == "../default"
    # a recorded folder keeps its comparison through --report-only
    (f / "report.md").unlink()
    assert benchmark.main(["--report-only", "--out", str(f)]) == 0
    assert "## Beside `../default`" in (f / "report.md").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        benchmark.main([*BASE, "--out", str(tmp_path / "x"), "--compare", str(tmp_path / "nowhere")])
    assert "no results.csv" in capsys.readouterr().err
