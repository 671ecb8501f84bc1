"""A mistyped flag or choice of channel-bench, channel-train or channel-bridge ends with "did you mean"."""

from __future__ import annotations

import pytest

from baselines import benchmark, train
from bridge import cli as bridge_cli
from channel_env.cli import ArgumentParser, suggest


@pytest.mark.parametrize("main, argv, hint", [
    (benchmark.main, ["--wrkers", "2"], "--wrkers: did you mean --workers?"),
    (benchmark.main, ["--protocol", "papr"], "did you mean paper?"),
    (benchmark.main, ["--no-progres", "--sed=3"], "--no-progres: did you mean --no-progress?; --sed: did you mean --seed"),
    (train.main, ["--vehicels", "3"], "--vehicels: did you mean --vehicles?"),
    (bridge_cli.main, ["--check", "x.toml", "--vehicel", "abe"], "--vehicel: did you mean --vehicle?"),
    # a mistyped mode flag is named before the missing mode is (argparse alone says only "required")
    (bridge_cli.main, ["--mision", "x.toml", "--vehicle", "abe"], "--mision: did you mean --mission?"),
    (bridge_cli.main, ["--simulatee", "x.toml"], "--simulatee: did you mean --simulate?"),
    # flags are never abbreviated: a prefix is refused, with the flag it may have meant
    (train.main, ["--timestep", "5"], "--timestep: did you mean --timesteps?"),
    (bridge_cli.main, ["--simul", "x.toml"], "--simul: did you mean --simulate?"),
])
def test_each_cli_suggests_the_closest_flag(main, argv, hint, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert hint in capsys.readouterr().err


def test_no_suggestion_for_a_flag_like_no_other_and_other_errors_untouched(capsys):
    p = ArgumentParser(prog="tool", allow_abbrev=False)
    p.add_argument("--workers", type=int)
    with pytest.raises(SystemExit):
        p.parse_args(["--zzz"])
    assert "--zzz is not an option of tool (see tool --help)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        p.parse_args(["--workers", "two"])
    err = capsys.readouterr().err
    assert "invalid int value: 'two'" in err and "did you mean" not in err
    assert suggest("pursiut", ["lawnmower", "pursuit", "pbacs"]) == ["pursuit"]


def test_bench_help_names_every_registered_policy_and_no_timing_of_its_own(capsys):
    import agents

    with pytest.raises(SystemExit):
        benchmark.main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "pursuit" in out and all(name in out for name in agents.POLICIES)
    assert "README's Figures table" in out and "20 s" not in out  # one source for the quick run's time
