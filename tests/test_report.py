"""The benchmark report's first-contact items: the figures' legends name every method that ran, a custom
run says what ran (and Table I has columns only for it), a finished folder holds no lock file, and a
bathymetry file given to ``--scenarios`` runs, is named in the report, or is refused clearly."""

from __future__ import annotations

import csv
import json

import pytest

from baselines import benchmark
from baselines.execute import COLUMNS, execute
from baselines.protocol import build_runs
from baselines.report import _run_text, write_report

TINY = ["--env", "estimator=cell_kalman", "--env", "max_time_s=600", "--no-progress", "--no-profile",
        "--workers", "1"]


def _row(policy, vehicles, timed_out, t=1000.0):
    row = dict.fromkeys(COLUMNS, 0)
    row.update(scenario="test-straight", policy=policy, vehicles=vehicles, run=0, seed=1, found=not timed_out,
               valid=not timed_out, mission_time_s=8000.0 if timed_out else t, timed_out=timed_out,
               time_on_channel_frac=0.0 if timed_out else 0.3, distance_m=100.0, lower_bound_s=100.0, wall_s=0.1)
    return row


def _folder(tmp_path, rows, **cfg):
    with open(tmp_path / "results.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([r[c] for c in COLUMNS])
    (tmp_path / "config.json").write_text(json.dumps({"protocol": "quick", "seed": 0, **cfg}))
    return tmp_path


def test_legends_name_methods_that_timed_out_at_the_smallest_team(tmp_path):
    # UCB timed out with 1 vehicle and finished with 3; MVI timed out in every run.
    rows = [_row("lawnmower", 1, False, 5000), _row("lawnmower", 3, False, 2000), _row("ucb", 1, True),
            _row("ucb", 3, False, 3000), _row("mvi", 1, True), _row("mvi", 3, True)]
    write_report(_folder(tmp_path, rows))
    for fig in ("fig3_mission_times.svg", "fig4_time_on_channel.svg"):
        svg = (tmp_path / fig).read_text()
        assert "<!-- UCB -->" in svg, fig
        assert "<!-- MVI (every run timed out) -->" in svg, fig
        assert "<!-- Lawnmower -->" in svg and svg.count("<!-- UCB -->") == 1


def test_custom_run_says_what_ran_and_table1_has_only_its_methods(tmp_path):
    rows = [_row("lawnmower", 2, False), _row("pbacs", 2, False)]
    report = (write_report(_folder(tmp_path, rows, custom=True, runs=1)))
    text = open(report).read()
    assert "protocol `quick`;" not in text
    assert ("custom run (the `quick` protocol's env options; scenarios test-straight; policies lawnmower, "
            "pbacs; vehicles 2; 1 run each)") in text
    header = next(ln for ln in text.splitlines() if ln.startswith("| vehicles | "))
    assert header == "| vehicles | Lawnmower: paper | Lawnmower: ours | PBACS: paper | PBACS: ours |"
    # the protocol's own run list still says so
    assert _run_text({"protocol": "quick", "custom": False}, ["paper-1"], ["pbacs"], [1]) == "protocol `quick`"


def test_cli_records_whether_the_run_list_is_the_protocols(tmp_path):
    out = tmp_path / "custom"
    assert benchmark.main(["--scenarios", "test-straight", "--policies", "random", "--vehicles", "1", "--runs", "1",
                           *TINY, "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["custom"] is True
    assert "custom run (" in (out / "report.md").read_text()
    assert not (out / ".lock").exists()  # a finished folder holds no lock file


def test_lock_is_removed_when_the_run_ends_and_held_while_it_runs(tmp_path):
    runs = build_runs("quick", scenarios=["test-straight"], policies=["random"], vehicles=[1], runs=1)
    res = execute(runs, {"estimator": "cell_kalman", "max_time_s": 60}, tmp_path, workers=1, progress=False)
    assert res["ran"] == 1 and not (tmp_path / ".lock").exists()
    from baselines.execute import ResultStore

    store = ResultStore(tmp_path)
    store.open()
    assert (tmp_path / ".lock").exists()
    with pytest.raises(RuntimeError, match="another benchmark"):
        ResultStore(tmp_path).open()
    store.close()
    assert not (tmp_path / ".lock").exists()
    again = ResultStore(tmp_path)
    again.open()  # free again
    again.close()


def test_scenarios_accepts_a_bathymetry_file_and_names_it(tmp_path):
    from channel_env import make_scenario
    from channel_env.loaders.arrays import save_npz

    path = tmp_path / "my_lake.npz"
    save_npz(make_scenario("test-straight"), path)
    out = tmp_path / "run"
    assert benchmark.main(["--scenarios", str(path), "--policies", "pbacs", "--vehicles", "2", "--runs", "1",
                           *TINY, "--out", str(out)]) == 0
    with open(out / "results.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["scenario"] == str(path) and row["found"] == "True"
    report = (out / "report.md").read_text()
    assert f"Scenarios: {path}." in report
    assert (out / "channels_my_lake.png").exists()


@pytest.mark.parametrize("content, match", [(b"not a grid at all\n", "not a bathymetry file"),
                                            (None, "not a bathymetry file")])
def test_scenarios_refuses_a_bad_file_clearly(tmp_path, capsys, content, match):
    path = tmp_path / "bad.npz"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--scenarios", str(path), "--policies", "lawnmower", "--vehicles", "1", *TINY,
                        "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert match in err and str(path) in err
    assert not (tmp_path / "o").exists()
