"""Typed configuration: the env's, channel-train's and the mission file's keys are typed settings, and
their defaults, checks, docs tables and key lists all come from them."""

import math

import pytest

import channel_env.config as config
from baselines.rl import train_config
from channel_env.config import ENV_KEYS, ENV_SETTINGS, default_config, make_config
from channel_env.onboard.config import ONBOARD_SETTINGS


def test_the_docs_tables_are_the_settings():
    assert config.docs_table() in config.__doc__, "regenerate the table: channel_env.config.docs_table()"
    assert train_config.docs_table() in train_config.__doc__
    for st in ENV_SETTINGS + train_config.TRAIN_SETTINGS:
        assert st.doc.strip() and st.describe().strip(), st.name


def test_the_defaults_are_the_settings():
    assert default_config() == {st.name: st.default for st in ENV_SETTINGS}
    assert list(default_config()) == [st.name for st in ENV_SETTINGS] and len(ENV_SETTINGS) == 44
    assert make_config({}).to_dict() == default_config()
    # the env's onboard keys are the onboard autonomy's settings (the same bounds, the same default)
    for st in ONBOARD_SETTINGS:
        env = ENV_KEYS["sonar_noise_std_ft" if st.name == "noise_std_ft" else st.name]
        assert (env.default, env.kind, env.lo, env.hi, env.lo_open, env.hi_open, env.none_ok) == \
            (st.default, st.kind, st.lo, st.hi, st.lo_open, st.hi_open, st.none_ok)


def _outside(st):
    """Values just outside each bound of a numeric setting, and the bound itself when it is allowed."""
    out, ok = [], []
    step = 1 if st.kind == "int" else 1e-6
    if st.lo is not None:
        out.append(st.lo if st.lo_open else st.lo - step)
        if not st.lo_open:
            ok.append(st.lo)
    if st.hi is not None:
        out.append(st.hi if st.hi_open else st.hi + step)
        if not st.hi_open:
            ok.append(st.hi)
    return out, ok


@pytest.mark.parametrize("st", [s for s in ENV_SETTINGS if s.kind in ("int", "float") and
                                (s.lo is not None or s.hi is not None)], ids=lambda s: s.name)
def test_every_bound_of_every_numeric_key_is_checked(st):
    bad, good = _outside(st)
    for v in bad:
        with pytest.raises(ValueError, match=f"config {st.name!r} must be"):
            make_config({st.name: v})
    for v in good:
        if st.odd and int(v) % 2 == 0:
            continue
        extra = {"n_vehicles": 16} if st.name == "render_vehicle" else {}
        assert make_config({st.name: v, **extra})[st.name] == v
    with pytest.raises(ValueError, match=f"config {st.name!r} must be"):
        make_config({st.name: math.nan})
    with pytest.raises(ValueError, match=f"config {st.name!r} must be"):
        make_config({st.name: "3"})


def test_bench_env_help_lists_every_key(capsys):
    from baselines import benchmark

    assert benchmark.main(["--env", "help"]) == 0
    out = capsys.readouterr().out
    for st in ENV_SETTINGS:
        assert f"  {st.name} (" in out
    assert "n_vehicles (3): an integer >= 1 and <= 16" in out


def test_the_mission_file_takes_the_envs_settings_for_the_keys_it_shares():
    from bridge import mission_file

    t = {table: {st.name: st for st in sts} for table, sts in mission_file._TABLES.items()}
    for table, key, env_key in (("motion", "speed_mps", "speed_mps"), ("motion", "turn_rate_dps", "turn_rate_dps"),
                                ("onboard", "window", "window"), ("onboard", "summary_cells", "summary_cells"),
                                ("sim", "sonar_noise_std_ft", "sonar_noise_std_ft"),
                                ("sim", "sonar_rate_hz", "sonar_rate_hz"), ("mission", "max_time_s", "max_time_s")):
        a, b = t[table][key], ENV_KEYS[env_key]
        assert (a.default, a.lo, a.hi, a.lo_open, a.hi_open) == (b.default, b.lo, b.hi, b.lo_open, b.hi_open)
    for st in ONBOARD_SETTINGS:
        assert t["onboard"][st.name] is st


def test_train_defaults_and_checks_come_from_its_settings():
    from baselines.train import _parser

    args = vars(_parser().parse_args([]))
    for key in ("vehicles", "maps", "eval_every", "checkpoint_every", "timesteps", "envs", "seed",
                "bc_episodes", "bc_epochs", "dagger_iters"):
        assert args[key] == train_config.TRAIN_KEYS[key].default, key
    assert args["algo"] == train_config.TRAIN_KEYS["algorithm"].default
    cfg = train_config.check_train_config({"out": "x"})
    assert cfg["vehicles"] == 3 and cfg["eval_maps"] == list(train_config.DEFAULT_EVAL_MAPS)
    with pytest.raises(ValueError, match="--vehicles must be >= 1 and <= 16, got 17"):
        train_config.check_train_config({"out": "x", "vehicles": 17})
    with pytest.raises(ValueError, match=r"unknown training config key\(s\) 'vehicle' \(did you mean 'vehicles'\?\)"):
        train_config.check_train_config({"out": "x", "vehicle": 2})
    with pytest.raises(ValueError, match="--timesteps must be >= 1"):
        train_config.check_train_config({"out": "x", "timesteps": 0})
    assert train_config.check_train_config({"out": "x", "timesteps": 0, "bc_policy": "pbacs"})["timesteps"] == 0
