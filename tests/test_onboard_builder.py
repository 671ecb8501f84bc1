"""One onboard builder: the env and the bridge build the same autonomy from the same settings.

``OnboardConfig`` (typed, frozen) and ``OnboardAutonomy.from_config`` are used by the env's ``Mission``
and the bridge's ``Backseat``; the mission file's ``[onboard]`` table takes every key the env's onboard
takes, with the same defaults and checks; the map period comes from the estimator; the bridge runs
either move model, and a waypoint-move policy drives a simulated Heron in the closed loop.
"""

import copy
import pickle
from pathlib import Path

import numpy as np
import pytest

import channel_env
from bridge.backseat import Backseat
from bridge.mission_file import MissionError, parse_mission, tomllib
from channel_env.config import default_config, make_config
from channel_env.onboard import OnboardAutonomy, OnboardConfig, OnboardConfigError
from channel_env.onboard.estimators import estimator_class
from channel_env.onboard.estimators.cell_kalman import CellKalman
from tests.conftest import simulator

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"

# every onboard key away from its default
ONBOARD = {"estimator": "cell_kalman", "estimator_options": {"prior_var_ft2": 400.0}, "map_period_s": 20.0,
           "min_confidence": 50.0, "outlier_gate_k": 3.0, "channel_test": "confident",
           "channel_confidence": 0.9, "channel_sounded": False}


class _Client:
    def moos_time(self):
        return 1000.0


def _mission_dict(onboard=None, **tables):
    d = tomllib.loads(EXAMPLE.read_text())
    d["onboard"].update(onboard or {})
    for t, kv in tables.items():
        d.setdefault(t, {}).update(kv)
    return d


def _settings(a: OnboardAutonomy) -> dict:
    """What an onboard autonomy was built with, read back from the built object."""
    return {"estimator": type(a.estimator).__name__, "noise_var": a.estimator.noise_var_ft2,
            "prior_var": getattr(a.estimator, "prior_var_ft2", None), "fusion": type(a.fusion).__name__,
            "map_period_s": getattr(a.fusion, "map_period_s", None), "min_confidence": a.min_confidence,
            "gate_k": None if a.gate is None else a.gate.k, "rule": a.channel_rule,
            "confidence": a.channel_confidence, "sounded": a.channel_sounded}


def test_the_bridge_builds_the_onboard_the_env_builds_for_the_same_keys():
    m = parse_mission(_mission_dict({**ONBOARD, "noise_std_ft": 0.5}))
    env_cfg = make_config({**ONBOARD, "sonar_noise_std_ft": 0.5, "scenario": "test-straight"})
    assert m.onboard == OnboardConfig.from_env_config(env_cfg)
    bridge = Backseat(m, "abe", client=_Client(), resume=False)
    env = channel_env.parallel_env(**{**ONBOARD, "sonar_noise_std_ft": 0.5}, scenario="test-straight", n_vehicles=3)
    env.reset(seed=0)
    a, b = _settings(bridge.onboard), _settings(simulator(env).onboard[0])
    assert a == b
    # and it is what was asked for, not two equal defaults
    assert a == {"estimator": "CellKalman", "noise_var": 0.25, "prior_var": 400.0, "fusion": "ShareSoundings",
                 "map_period_s": 20.0, "min_confidence": 50.0, "gate_k": 3.0, "rule": "confident",
                 "confidence": 0.9, "sounded": False}


def test_the_mission_file_defaults_are_the_envs():
    m = parse_mission(_mission_dict())
    assert m.onboard == OnboardConfig.from_env_config(default_config()) == OnboardConfig()
    assert m.cfg["motion"]["move_model"] == default_config()["move_model"]
    assert m.cfg["motion"]["turn_rate_dps"] == default_config()["turn_rate_dps"]
    off = parse_mission(_mission_dict({"outlier_gate_k": "off"}))     # TOML has no null
    assert off.onboard.outlier_gate_k is None


@pytest.mark.parametrize("key, value, why", [
    ("outlier_gate_k", -1.0, "must be > 0, got -1.0"),
    ("channel_test", "median", "must be one of 'mean', 'confident', got 'median'"),
    ("channel_confidence", 1.0, "must be > 0.5 and < 1, got 1.0"),
    ("channel_sounded", "yes", "must be true or false, got 'yes'"),
    ("min_confidence", 101.0, "must be >= 0 and <= 100, got 101.0"),
    ("estimator_options", {"bogus": 1}, "has unknown option(s) 'bogus' for ExactGP"),
])
def test_bad_onboard_values_get_the_same_message_in_the_env_and_the_mission_file(key, value, why):
    with pytest.raises(MissionError) as mf:
        parse_mission(_mission_dict({key: value}))
    with pytest.raises(ValueError) as ev:
        make_config({key: value})
    assert str(mf.value).startswith(f"onboard.{key}: {why}")
    assert str(ev.value).startswith(f"config {key!r} {why}")


@pytest.mark.parametrize("table, key, value, match", [
    ("onboard", "outlier_gate", 5.0, r"onboard.outlier_gate: unknown key \(did you mean 'outlier_gate_k'\?\)"),
    ("motion", "move_model", "wheels", "motion.move_model: must be one of 'heading', 'waypoint', got 'wheels'"),
    ("motion", "turn_rate_dps", 0.0, "motion.turn_rate_dps: must be > 0"),
    ("onboard", "fusion", "gossip", "onboard.fusion: 'gossip' is unknown"),
])
def test_bad_keys_and_values_are_refused_naming_them(table, key, value, match):
    with pytest.raises(MissionError, match=match):
        parse_mission(_mission_dict(**{table: {key: value}}))


def test_onboard_config_is_frozen_and_checked():
    c = OnboardConfig(estimator="cell_kalman", fusion_options={"share_period_s": 10.0})
    with pytest.raises(AttributeError):
        c.estimator = "exact_gp"
    with pytest.raises(TypeError):
        c.fusion_options["share_period_s"] = 1.0
    assert pickle.loads(pickle.dumps(c)) == c and copy.deepcopy(c) is c
    with pytest.raises(OnboardConfigError, match="noise_std_ft must be >= 0"):
        OnboardConfig(noise_std_ft=-1.0)
    with pytest.raises(TypeError, match="OnboardConfig"):
        OnboardAutonomy.from_config("v", None, None, {"estimator": "cell_kalman"})


def test_the_map_period_comes_from_the_estimator():
    assert CellKalman.map_period_options(None, 20.0) == {"map_period_s": 20.0}          # share_soundings
    assert CellKalman.map_period_options("mdkc", 20.0) == {}
    assert estimator_class("exact_gp").map_period_options(None, 20.0) == {}
    assert estimator_class("exact_gp").map_period_options("share_soundings", 20.0) == {}
    c = OnboardConfig(estimator="cell_kalman", map_period_s=20.0)
    assert c.fusion_kwargs() == {"map_period_s": 20.0}
    # the user's own fusion option wins over the config's period
    assert OnboardConfig(estimator="cell_kalman", map_period_s=20.0,
                         fusion_options={"map_period_s": 60.0}).fusion_kwargs() == {"map_period_s": 60.0}

    class Declares(CellKalman):          # a new estimator says what it needs: no name check to edit
        name = "declares"
        default_fusion = "share_soundings"
        map_period_fusions = ("share_soundings",)

    assert Declares.map_period_options(None, 12.0) == {"map_period_s": 12.0}

    class Silent(CellKalman):
        map_period_fusions = ()

    assert Silent.map_period_options(None, 12.0) == {}


def test_the_bridge_takes_the_move_model_of_the_mission_file(tmp_path):
    m = parse_mission(_mission_dict(motion={"move_model": "waypoint", "turn_rate_dps": 90.0},
                                    safety={"log_dir": str(tmp_path)}))
    b = Backseat(m, "abe", client=_Client(), resume=False)
    assert b.moves.model == "waypoint" and b.moves.n_actions == 8
    assert b.moves.turn_s[0, 4] == pytest.approx(2.0)            # 180 degrees at 90 deg/s
    # the start pose is the env's, whatever the move model
    h = Backseat(parse_mission(_mission_dict(safety={"log_dir": str(tmp_path)})), "abe", client=_Client(),
                 resume=False)
    assert b.start_pose() == h.start_pose()
    assert h.moves.model == "heading" and h.moves.n_actions == 3


def test_a_waypoint_policy_drives_a_simulated_heron_in_the_closed_loop(tmp_path, monkeypatch):
    """A waypoint-move PBACS on one simulated Heron (lockstep): it takes moves a heading policy cannot
    (actions 3-7), the Heron reaches every waypoint it is sent to, and the mission finds a valid channel."""
    import bridge.fleet as fleet
    from bridge.safety import read_log

    seen: dict[str, list] = {}

    class Recording(fleet.SimulatedHeron):
        def step(self):
            super().step()
            seen.setdefault(self.name, []).append((self.x, self.y))

    monkeypatch.setattr(fleet, "SimulatedHeron", Recording)
    d = _mission_dict(motion={"move_model": "waypoint", "lead_distance_m": 10.0},
                      fleet={"names": ["abe"]}, safety={"nav_max_age_s": 15.0, "sonar_max_age_s": 15.0})
    m = parse_mission(d)
    r = fleet.run_fleet(m, time_warp=10.0, wall_budget_s=120.0, log_dir=tmp_path, lockstep=True)
    assert r.errors == [] and r.found and r.valid, r
    recs = read_log(r.logs["abe"])["records"]
    decides = [x for x in recs if x["k"] == "decide"]
    assert decides and all(x["legal"] for x in decides)
    assert any(x["action"] >= 3 for x in decides)            # a heading policy has only 0-2
    track = np.array(seen["abe"])
    for x in decides[:-1]:                                    # the last one may be cut by the find
        wx, wy = x["waypoint"]
        assert np.hypot(track[:, 0] - wx, track[:, 1] - wy).min() <= m.cfg["motion"]["lead_distance_m"] + 1.0


def _marginal_mission(tmp_path, onboard=None):
    """One vehicle on a 6 x 3 map of 20 m cells: a 23 ft channel down the middle column whose cell
    (3, 1) is 19.8 ft, 0.2 ft short of the 20 ft threshold (issue 24, bug 10: cell (8, 13))."""
    from channel_env.bathymetry import Bathymetry
    from channel_env.loaders.arrays import save_npz

    depth = np.full((6, 3), 12.0)
    depth[:, 1] = 23.0
    depth[3, 1] = 19.8
    b = Bathymetry(depth, 20.0, origin_xy_m=(-30.0, 60.0), threshold_ft=20.0, name="marginal")
    save_npz(b, tmp_path / "marginal.npz")
    d = _mission_dict(onboard, survey={"prior": str(tmp_path / "marginal.npz")}, fleet={"names": ["abe"]},
                      safety={"log_dir": str(tmp_path)}, motion={"lead_distance_m": 6.0})
    del d["survey"]["polygon_latlon"], d["survey"]["cell_size_m"], d["survey"]["rotation_deg"], \
        d["survey"]["threshold_ft"]
    return b, parse_mission(d)


@pytest.mark.parametrize("onboard, declared", [
    ({}, True),                                                            # the paper's mean test
    ({"channel_test": "confident", "estimator_options": {"calibrated": True}}, False),
])
def test_a_cell_just_below_the_threshold_is_a_false_channel_only_under_the_mean_test(tmp_path, onboard, declared):
    """Bug 10's cause: 17 soundings of a 19.8 ft cell with 1 ft noise average 20.1 ft about one time in
    five (here, exactly); the mean test then declares a channel through it, in the bridge as in the env.
    The confident test with a calibrated variance, which the mission file now takes, does not."""
    b, m = _marginal_mission(tmp_path, onboard)
    bs = Backseat(m, "abe", client=_Client(), resume=False)
    geo, rng = m.geometry, np.random.default_rng(3)
    t, xs, ys, ds = [], [], [], []
    for r in range(6):
        x, y = geo.centers_xy[r * 3 + 1]
        e = rng.standard_normal(17)
        e = e - e.mean() + (0.3 if r == 3 else 0.0)          # that cell's 17 readings average 20.1 ft
        t += list(1.0 + 0.5 * (17 * r + np.arange(17)))           # 0.5 s apart: the GP's intake
        xs += list(x + rng.uniform(-8, 8, 17))
        ys += list(y + rng.uniform(-8, 8, 17))
        ds += list(b.depth_ft[r, 1] + e)
    a = bs.onboard
    assert a.add_soundings(np.array(t), np.array(xs), np.array(ys), np.array(ds), np.full(len(t), 100.0)) == len(t)
    while a.next_event_time() <= 81.0:
        te = a.next_event_time()
        a.send_phase(te)
        a.receive_phase(te)
    assert a.version >= 1 and a.belief.mean[3, 1] > 20.0        # the belief mean is over the threshold
    assert (a.channel is not None) == declared
    if declared:
        assert (3, 1) in a.channel and not b.is_valid_channel(a.channel, 20.0)
