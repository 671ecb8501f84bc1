"""The benchmark (``baselines``): run lists and seeds, --env parsing, local / pool / Dask runs giving the
same rows, resuming after an interruption, and the report files. Small maps (``test-straight``) and
the ``cell_kalman`` estimator keep it fast."""

from __future__ import annotations

import csv
import json
import zlib

import numpy as np
import pytest

from baselines import benchmark
from baselines.execute import COLUMNS, ResultStore, execute
from baselines.protocol import build_runs, parse_env_options, parse_value, run_seed

POLICIES = ["random", "lawnmower"]
ENV = ["--env", "estimator=cell_kalman", "--env", "max_time_s=600"]
BASE = ["--protocol", "quick", "--scenarios", "test-straight", "--policies", *POLICIES, "--vehicles", "1", "2", "--runs", "2", *ENV,
        "--no-progress"]
N_RUNS = len(POLICIES) * 2 * 2


def _rows(out):
    """results.csv as sorted string rows without wall_s; asserts one row per key."""
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == COLUMNS
        rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in reader]
    keys = [(r["scenario"], r["policy"], r["vehicles"], r["run"]) for r in rows]
    assert len(keys) == len(set(keys)), "duplicate rows"
    return sorted(rows, key=lambda r: (r["scenario"], r["policy"], int(r["vehicles"]), int(r["run"])))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run in this process (--workers 1), with the profile and the report."""
    out = tmp_path_factory.mktemp("ref")
    assert benchmark.main([*BASE, "--workers", "1", "--out", str(out)]) == 0
    return out


# ----------------------------------------------------------------------------- run lists and seeds
def test_protocol_sizes():
    paper = build_runs("paper")
    assert len(paper) == 640
    counts = {}
    for r in paper:
        counts[r.policy] = counts.get(r.policy, 0) + 1
    assert counts == {"lawnmower": 40, "pbacs": 200, "ucb": 200, "mvi": 200}
    quick = build_runs("quick")
    assert len(quick) == 16 and {r.vehicles for r in quick} == {1, 3}
    assert len({r.key for r in paper}) == 640


def test_seeds_paired_and_order_independent():
    a = build_runs("paper", seed=7)
    b = build_runs("paper", scenarios=[f"paper-{i}" for i in range(10, 0, -1)], vehicles=[4, 3, 2, 1],
                   policies=["mvi", "ucb", "pbacs", "lawnmower"], seed=7)
    assert {r.key: r.seed for r in a} == {r.key: r.seed for r in b}
    by = {}
    for r in a:
        by.setdefault((r.scenario, r.vehicles, r.run), set()).add(r.seed)
    assert all(len(s) == 1 for s in by.values())  # the same seed for every policy
    want = np.random.SeedSequence([7, zlib.crc32(b"paper-3"), 2, 4]).generate_state(1)[0]
    assert run_seed(7, "paper-3", 2, 4) == int(want)
    assert len({r.seed for r in a}) == len(by)
    assert run_seed(8, "paper-3", 2, 4) != run_seed(7, "paper-3", 2, 4)


# ----------------------------------------------------------------------------- --env parsing
def test_env_values_parse_to_types():
    assert parse_value("None") is None and parse_value("null") is None
    assert parse_value("true") is True and parse_value("False") is False
    assert parse_value("3") == 3 and isinstance(parse_value("3"), int)
    assert parse_value("2.5") == 2.5 and parse_value("1e3") == 1000.0
    assert parse_value('{"ks": 0.005}') == {"ks": 0.005}
    assert parse_value("exact_gp") == "exact_gp"
    env = parse_env_options(["estimator=cell_kalman", "max_time_s=600", "threshold_ft=None",
                             "node_reports=false", "comms_range_m=200.5", 'estimator_options={}'])
    assert env == {"estimator": "cell_kalman", "max_time_s": 600, "threshold_ft": None, "node_reports": False,
                   "comms_range_m": 200.5, "estimator_options": {}}


@pytest.mark.parametrize("item, match", [
    ("comms_rang_m=3", "unknown config key"),
    ("speed_mps=-1", "speed_mps"),
    ("node_reports=1", "node_reports"),
    ("estimator=nope", "estimator"),
    ("n_vehicles=3", "run list"),
    ("noequals", "key=value"),
])
def test_env_errors(item, match):
    with pytest.raises(ValueError, match=match):
        parse_env_options([item])


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--env", "comms_rang_m=3", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "did you mean 'comms_range_m'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--policies", "ppo:model.zip", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "model file 'model.zip' does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--policies", "dqn:model.zip", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "unknown kind 'dqn'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark.main(["--policies", "nope", "--out", str(tmp_path / "x")])
    assert "unknown policy 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark.main(["--scenarios", "paper-99", "--out", str(tmp_path / "x")])
    assert "unknown scenario" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bare_command_is_the_quick_protocol_and_no_abbreviations(capsys):
    # A bare `channel-bench` must not start the 640-run paper protocol; a typo of an option is an error.
    args = benchmark._parser().parse_args([])
    assert args.protocol == "quick" and len(build_runs(args.protocol)) == 16
    with pytest.raises(SystemExit) as e:
        benchmark._parser().parse_args(["--vehicle", "2"])
    assert e.value.code == 2 and "unrecognized arguments: --vehicle" in capsys.readouterr().err


def test_interrupt_prints_the_exact_resume_command(tmp_path, monkeypatch, capsys):
    import baselines.execute

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(baselines.execute, "execute", interrupted)
    monkeypatch.chdir(tmp_path)
    args = ["--scenarios", "test-straight", "--policies", "random", "--vehicles", "1", *ENV, "--no-progress"]
    assert benchmark.main(args) == 130
    err = capsys.readouterr().err
    out_dir = next((tmp_path / "runs").iterdir())  # the dated folder this run created
    want = benchmark.resume_command(args, f"runs/{out_dir.name}")
    assert want in err and f"--out runs/{out_dir.name}" in want
    assert want.startswith("channel-bench --scenarios test-straight")
    # with --out given, it is repeated unchanged
    assert benchmark.resume_command(["--out", "x y"], "x y") == "channel-bench --out 'x y'"


def test_all_timed_out_run_warns_and_draws_notes(tmp_path, capsys):
    args = ["--scenarios", "test-straight", "--policies", "random", "--vehicles", "1", "--runs", "2",
            "--env", "estimator=cell_kalman", "--env", "max_time_s=30", "--no-progress", "--no-profile",
            "--workers", "1", "--out", str(tmp_path)]
    assert benchmark.main(args) == 0
    out = capsys.readouterr().out
    assert "random     1 vehicle : found 0/2; timed out 2" in out
    assert "warning: no run found a channel" in out and f"report: {tmp_path}" in out
    svg = (tmp_path / "fig3_mission_times.svg").read_text()
    assert "no mission ended before the time limit" in svg  # a note, not an empty axis
    assert "no run found a channel" in (tmp_path / "fig4_time_on_channel.svg").read_text()
    assert "true depth (ft)" in (tmp_path / "channels_test-straight.svg").read_text()  # the colour bar


def test_help_says_what_quick_runs(capsys):
    with pytest.raises(SystemExit):
        benchmark.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "quick = scenarios paper-1 and paper-6 x vehicles 1 and 3 x 1 run each" in text and "16 runs" in text


# ----------------------------------------------------------------------------- runs and files
def test_reference_rows_and_report(reference):
    rows = _rows(reference)
    assert len(rows) == N_RUNS
    assert {r["policy"] for r in rows} == set(POLICIES)
    want = {r.key: r.seed for r in build_runs("quick", scenarios=["test-straight"], policies=POLICIES,
                                                    vehicles=[1, 2], runs=2)}
    assert {(r["scenario"], r["policy"], int(r["vehicles"]), int(r["run"])): int(r["seed"]) for r in rows} == want
    lb = {r["vehicles"]: float(r["lower_bound_s"]) for r in rows}
    assert lb["1"] == pytest.approx(2 * lb["2"]) and lb["1"] > 0
    cfg = json.loads((reference / "config.json").read_text())
    assert cfg["env"] == {"estimator": "cell_kalman", "max_time_s": 600} and cfg["seed"] == 0
    assert cfg["env_config"]["speed_mps"] == 2.4 and "numpy" in cfg["versions"] and "pettingzoo" in cfg["versions"]
    assert set(cfg) >= {"git_commit", "command", "n_runs", "runs_per_policy"}
    report = (reference / "report.md").read_text()
    assert "Table I" in report and "Speed" in report and "estimator |" in report
    # Table I shows our own timeout counts: the lawnmower row for 1 vehicle, computed from the rows
    lm1 = [r for r in rows if r["policy"] == "lawnmower" and r["vehicles"] == "1"]
    ours = f"{sum(r['timed_out'] == 'True' for r in lm1)}/{len(lm1)}"
    line = next(ln for ln in report.splitlines() if ln.startswith("| 1 |"))
    assert line.split(" | ")[2] == ours  # columns: vehicles, lawnmower paper, lawnmower ours, ...
    assert "CPU-minutes" in report and "extrapolated" in report and "Estimated paper protocol" not in report
    for stem in ("fig3_mission_times", "fig4_time_on_channel", "channels_test-straight"):
        for ext in ("png", "svg"):
            assert (reference / f"{stem}.{ext}").stat().st_size > 0
    gj = json.loads((reference / "channels.geojson").read_text())
    assert gj["type"] == "FeatureCollection"
    found = [r for r in rows if r["found"] == "True"]
    assert len(gj["features"]) == len(found) and len(found) > 0
    for feat in gj["features"]:
        lon, lat = np.asarray(feat["geometry"]["coordinates"]).T
        assert feat["geometry"]["type"] == "LineString"
        assert np.all(np.abs(lat - 42.358) < 0.05) and np.all(np.abs(lon + 71.09) < 0.05)
    chans = ResultStore(reference).read_channels()
    assert len(chans) == N_RUNS
    prof = json.loads((reference / "profile.json").read_text())
    assert set(prof["seconds"]) == {"estimator", "consensus", "planner", "env", "other"}


def test_rerun_is_a_no_op(reference, tmp_path):
    before = (reference / "results.csv").read_text()
    assert benchmark.main([*BASE, "--workers", "1", "--out", str(reference), "--no-profile"]) == 0
    assert (reference / "results.csv").read_text() == before


def test_pool_of_two_workers_gives_the_same_rows(reference, tmp_path):
    assert benchmark.main([*BASE, "--workers", "2", "--out", str(tmp_path), "--no-profile"]) == 0
    assert _rows(tmp_path) == _rows(reference)


def test_resume_after_interruption(reference, tmp_path):
    runs = build_runs("quick", scenarios=["test-straight"], policies=POLICIES, vehicles=[1, 2], runs=2)
    env = {"estimator": "cell_kalman", "max_time_s": 600}
    res = execute(runs, env, tmp_path, workers=1, progress=False, limit=3)  # stopped after 3 runs
    assert res["ran"] == 3
    # a crash while writing: a torn csv line and an orphan channel line
    with open(tmp_path / "results.csv", "a") as f:
        f.write("test-straight,random,2,1,123,Tr")
    with open(tmp_path / "channels.jsonl", "a") as f:
        f.write(json.dumps({"scenario": "test-straight", "policy": "random", "vehicles": 2, "run": 1}) + "\n")
    assert benchmark.main([*BASE, "--workers", "2", "--out", str(tmp_path), "--no-profile"]) == 0
    assert _rows(tmp_path) == _rows(reference)
    assert len(ResultStore(tmp_path).read_channels()) == N_RUNS
    assert sum(1 for _ in open(tmp_path / "channels.jsonl")) == N_RUNS


def test_truncated_results_resume(reference, tmp_path):
    lines = (reference / "results.csv").read_text().splitlines(keepends=True)
    (tmp_path / "results.csv").write_text("".join(lines[:1 + 2]))  # header + 2 rows
    (tmp_path / "config.json").write_text((reference / "config.json").read_text())
    assert benchmark.main([*BASE, "--workers", "1", "--out", str(tmp_path), "--no-profile"]) == 0
    assert _rows(tmp_path) == _rows(reference)


def test_resume_refuses_another_configuration(reference, tmp_path, capsys):
    (tmp_path / "config.json").write_text((reference / "config.json").read_text())
    args = [*BASE, "--env", "drop_prob=0.5", "--out", str(tmp_path)]
    assert benchmark.main(args) == 2
    assert "another configuration" in capsys.readouterr().err


def test_dask_local_cluster_gives_the_same_rows(reference, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  protocol="tcp://", host="127.0.0.1") as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        code = benchmark.main([*BASE, "--dask-scheduler", cluster.scheduler_address, "--out", str(tmp_path),
                               "--no-profile"])
    assert code == 0
    assert _rows(tmp_path) == _rows(reference)


def test_report_only_rebuilds(reference, tmp_path):
    for name in ("results.csv", "channels.jsonl", "config.json"):
        (tmp_path / name).write_text((reference / name).read_text())
    assert benchmark.main(["--report-only", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "report.md").read_text().startswith("# Channel-finding benchmark")
    assert (tmp_path / "fig3_mission_times.svg").exists()
