"""Mission files: the example validates, a bad field is named, --check, policy specs, pymoos adapter."""

import subprocess
import sys
import types
from pathlib import Path

import pytest

from bridge import cli
from bridge.mission_file import MissionError, load_mission, parse_mission, tomllib
from bridge.policy_loader import PolicyError, check_spec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"


def _base():
    return tomllib.loads(EXAMPLE.read_text())


def test_example_mission_is_valid_and_its_grid_is_the_documented_box():
    m = load_mission(EXAMPLE)
    assert m.names == ("abe", "ben", "cal") and m.geometry.shape == (15, 10)
    assert int(m.geometry.navigable.sum()) == 150 and m.geometry.cell_size_m == 20.0
    # the polygon corners came from the datum's local (+-100, +-150) m: the grid sits there
    assert m.geometry.origin_xy_m == pytest.approx((-100.0, 150.0), abs=0.05)


@pytest.mark.parametrize("table, key, value, match", [
    ("survey", "cell_size_m", -5, "survey.cell_size_m: must be > 0"),
    ("datum", "lat", 123.0, "datum"),
    ("fleet", "names", ["abe", "abe"], "fleet.names: has duplicates"),
    ("fleet", "names", ["a b"], "fleet.names"),
    ("onboard", "estimator", "kalman", "onboard.estimator: 'kalman' is unknown"),
    ("onboard", "window", 10, "onboard.window: must be odd"),
    ("moos", "port", 0, "moos.port"),
    ("moos", "time_warp", 0, "moos.time_warp"),
    ("vars", "waypoint_update", "WPT UPDATE", "vars.waypoint_update"),
    ("motion", "lead_distance_m", 25.0, "motion.lead_distance_m: must be < the cell size"),
    ("arming", "deploy", "yes", "arming.deploy: must be true or false"),
    ("motion", "sped_mps", 2.0, r"motion.sped_mps: unknown key \(did you mean 'speed_mps'\?\)"),
    ("comms", "max_msg_length", 50, "comms.max_msg_length"),
])
def test_a_bad_field_is_named(table, key, value, match):
    d = _base()
    d[table][key] = value
    with pytest.raises(MissionError, match=match):
        parse_mission(d)


def test_structural_errors_are_named():
    d = _base()
    del d["datum"]["lon"]
    with pytest.raises(MissionError, match="datum.lon: is required"):
        parse_mission(d)
    d = _base()
    d["vehicles"] = {"zed": {"port": 9001}}
    with pytest.raises(MissionError, match="vehicles.zed: is not in fleet.names"):
        parse_mission(d)
    d = _base()
    d["vehicles"] = {"abe": {"start": [99, 0, 4]}}
    with pytest.raises(MissionError, match="vehicles.abe.start"):
        parse_mission(d)
    d = _base()
    d["survey"]["scenario"] = "test-straight"
    d["survey"].pop("polygon_latlon")
    with pytest.raises(MissionError, match="survey.cell_size_m: comes from the scenario"):
        parse_mission(d)
    d = _base()
    d["bogus"] = {}
    with pytest.raises(MissionError, match="bogus: unknown table"):
        parse_mission(d)


def test_check_cli_validates_without_connecting(tmp_path, capsys):
    assert cli.main(["--check", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "abe: MOOSDB localhost:9000, start cell (0, 2)" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(EXAMPLE.read_text().replace("cell_size_m = 20.0", "cell_size_m = -1"))
    assert cli.main(["--check", str(bad)]) == 2
    assert "survey.cell_size_m" in capsys.readouterr().err


def test_python_dash_m_bridge_runs_the_cli():
    r = subprocess.run([sys.executable, "-m", "bridge", "--check", str(EXAMPLE)], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1], timeout=120)
    assert r.returncode == 0 and "OK" in r.stdout


def test_policy_specs():
    check_spec("pbacs")
    with pytest.raises(PolicyError, match="unknown policy 'pbcas'"):
        check_spec("pbcas")
    with pytest.raises(PolicyError, match="no model file at 'models/m.zip'"):
        check_spec("maskable_ppo:models/m.zip")
    with pytest.raises(PolicyError, match="needs a path"):
        check_spec("ppo:")


def test_pymoos_adapter_against_a_fake_pymoos(monkeypatch):
    calls = []

    class Msg:
        def __init__(self, k, v, t):
            self.k, self.v, self.t = k, v, t

        def key(self): return self.k
        def is_double(self): return isinstance(self.v, float)
        def is_binary(self): return False
        def double(self): return self.v
        def string(self): return self.v
        def time(self): return self.t
        def source(self): return "iM300"

    class Comms:
        def __init__(self): self.up, self.cb = False, None
        def set_on_connect_callback(self, f): self.cb = f
        def run(self, host, port, name):
            calls.append(("run", host, port, name))
            self.up = True
            self.cb()
        def is_connected(self): return self.up
        def register(self, k, i): calls.append(("register", k, i))
        def notify(self, k, v, t): calls.append(("notify", k, v, t))
        def fetch(self): return [Msg("NAV_X", 3.5, 10.0), Msg("WPT_STAT", "index=1", 11.0)]
        def close(self, nice): calls.append(("close",))

    fake = types.SimpleNamespace(comms=Comms, time=lambda: 42.0)
    monkeypatch.setitem(sys.modules, "pymoos", fake)
    from bridge.pymoos_backend import PyMOOSClient

    c = PyMOOSClient("channel_bridge", "localhost", 9000)
    c.register("NAV_X")
    c.connect()                        # the on-connect callback registers what was asked before
    c.notify("WPT_UPDATE", "points=pts={1,2}#speed=2")
    mail = c.exchange()
    c.close()
    assert ("run", "localhost", 9000, "channel_bridge") in calls
    assert ("register", "NAV_X", 0.0) in calls
    assert ("notify", "WPT_UPDATE", "points=pts={1,2}#speed=2", 42.0) in calls
    assert [(m.key, m.data_type, m.value, m.time) for m in mail] == [("NAV_X", "D", 3.5, 10.0),
                                                                     ("WPT_STAT", "S", "index=1", 11.0)]


def test_pymoos_missing_gives_an_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "pymoos", None)
    from bridge.pymoos_backend import PyMOOSClient

    with pytest.raises(ImportError, match="needs pymoos"):
        PyMOOSClient("x")
