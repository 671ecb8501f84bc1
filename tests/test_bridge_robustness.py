"""What a real vehicle and a real MOOSDB do to the bridge (issue 24): NAV_X / NAV_Y with their own
stamps, a restart mid-leg, a MOOSDB that comes up after the bridge, garbage and impossible readings
on every input variable, holds that last, and logs that stay small."""

import json
import logging
import socket
import threading
from pathlib import Path

import numpy as np
import pytest
from bridge_fixtures import EXAMPLE, T0, FakeClient, _bridge, _mission, _nav, column_channel_mission

from bridge import cli, wire
from bridge.backseat import HOLD_REPEAT_S, Backseat
from bridge.client import MOOSClient, MOOSError, connect_retrying
from bridge.fleet import run_fleet
from bridge.heron_sim import SimulatedHeron
from bridge.mission_file import MissionError, load_mission
from bridge.navigation import NavPairer, pair_fixes
from bridge.safety import read_log
from bridge.standin_db import StandInDB
from channel_env.bathymetry import Bathymetry

INPUTS = ("NAV_X", "NAV_Y", "NAV_HEADING", "NAV_SPEED", "PING_DISTANCE", "PING_CONFIDENCE")


# ----------------------------------------------------------------------------- NAV pairing
def test_nav_x_and_y_pair_by_nearest_stamp_from_the_first_fix_and_interpolate():
    # the case: two Notify calls, two MOOSTime() stamps, no previous fix
    assert pair_fixes({100.0: 5.0}, {100.001: 6.0}, None) == [(100.0, 5.0, 6.0), (100.001, 5.0, 6.0)]
    assert pair_fixes({100.0: 5.0}, {101.0: 6.0}, None) == []             # 1 s apart: not one fix
    p = NavPairer(tol_s=0.5)
    assert p.add({10.0: 0.0}, {}) == []                                    # X alone: no fix yet
    # Y at 10.2, X on both sides: X interpolated to Y's stamp (2.0 at 10.2 between 0 at 10 and 10 at 11)
    # (none at 11.0: the nearest Y is 0.8 s away)
    fixes = p.add({11.0: 10.0}, {10.2: 7.0})
    assert len(fixes) == 1 and fixes[0] == pytest.approx((10.2, 2.0, 7.0))
    assert p.add({10.1: 99.0}, {10.1: 99.0}) == []                         # older than the last fix: never
    with pytest.raises(ValueError, match="tol_s"):
        NavPairer(tol_s=-1.0)


def test_a_real_moosdb_passes_each_nav_stamp_through_and_they_pair(tmp_path):
    # tests/fixtures/moos_nav_stamps.jsonl: traffic recorded from a MOOSDB built from core-moos
    # (examples/bridge/check_real_moosdb.py --record): 'iM300' posts NAV_X at t, NAV_Y at t + 0.001.
    path = Path(__file__).parent / "fixtures" / "moos_nav_stamps.jsonl"
    recs = [json.loads(ln) for ln in path.read_text().splitlines()[1:]]
    sent = [m for r in recs if r["dir"] == "client->db" and r["kind"] == "packet"
            for m in wire.decode_packet(bytes.fromhex(r["hex"])) if m.type == "N"]
    got = [m for r in recs if r["dir"] == "db->client" and r["client"] == "probe"
           for m in wire.decode_packet(bytes.fromhex(r["hex"])) if m.type == "N"]
    assert [m.key for m in got] == ["NAV_X", "NAV_Y"]
    assert [m.time for m in got] == [m.time for m in sent] and got[1].time - got[0].time == pytest.approx(1e-3, abs=1e-5)
    fixes = NavPairer().add({got[0].time: got[0].dval}, {got[1].time: got[1].dval})
    assert fixes and fixes[0][1:] == (5.0, 6.0)


def test_a_driver_that_stamps_x_and_y_apart_gets_a_decision_within_one_nav_period(tmp_path):
    b, c = _bridge(tmp_path)
    x, y = b.centre(*b.start_pose()[:2])
    c.mail("NAV_X", x, T0 + 1.0)
    c.mail("NAV_Y", y, T0 + 1.013)                                         # iM300: its own MOOSTime()
    c.mail("NAV_HEADING", 180.0, T0 + 1.02)
    c.mail("NAV_SPEED", 0.0, T0 + 1.03)
    c.t = T0 + 1.05
    b.step()
    assert len(b.nav) >= 1 and b.decisions == 1


def test_the_simulated_heron_stamps_each_nav_variable_apart_with_seeded_jitter():
    truth = Bathymetry(np.full((4, 4), 25.0), 10.0, threshold_ft=20.0, name="t")
    v = load_mission(EXAMPLE).cfg["vars"]
    stamps = []
    for _ in range(2):
        c = FakeClient()
        h = SimulatedHeron("abe", c, truth, (15.0, 15.0), rng=np.random.default_rng(1), vars=v,
                           nav_stamp_jitter_s=0.05, stamp_rng=np.random.default_rng(7))
        h.start()
        stamps.append({k: t for k, _, t in c.posts if k.startswith("NAV_")})
    assert stamps[0] == stamps[1]                                          # seeded: the same stamps
    ts = sorted(stamps[0].values())
    assert len(set(ts)) == 4 and ts[-1] - T0 <= 0.05 and ts[0] >= T0
    with pytest.raises(ValueError, match="nav_stamp_jitter_s"):
        SimulatedHeron("abe", FakeClient(), truth, (15.0, 15.0), rng=np.random.default_rng(1), vars=v,
                       nav_stamp_jitter_s=-0.1)


# ----------------------------------------------------------------------------- restart
def _tiny_mission(tmp_path) -> Path:
    """Two lawnmower vehicles on an 8 x 6 map, a channel down column 4 (the restart in the closed loop:
    tests/test_bridge_restart.py)."""
    return column_channel_mission(tmp_path, "tiny", (8, 6), 4, "lawnmower", (-30.0, 40.0))


def test_resume_restores_the_pose_and_the_counters_and_decide_records_carry_the_post_time(tmp_path):
    b, c = _bridge(tmp_path)
    act = b.policy.act

    def slow_act(obs, t):                                 # a 0.9 s policy computation
        c.t += 0.9
        return act(obs, t)

    b.policy.act = slow_act
    for _ in range(3):
        r, col, _ = b.target
        _nav(c, *b.centre(r, col))
        b.step()
        c.t += 0.5
    c.mail("NAV_X", "garbage")
    b.step()
    dec = [x for x in read_log(b.log_path)["records"] if x["k"] == "decide"]
    assert [round(d["t_post"] - d["t"], 3) for d in dec] == [0.9, 0.9, 0.9]
    pose = b.onboard.pose
    b.close()
    c2 = FakeClient(c.t + 3.0)
    b2 = Backseat(_mission(tmp_path), "abe", client=c2)
    b2.start()
    assert b2.onboard.pose == pose and b2.decisions == 3 and b2.ignored == 1
    assert "decisions=3,ignored=1" in c2.posted("CHANNEL_BRIDGE_STATUS")[-1]
    b2.step()                                             # mid-leg, no decision due: must not crash
    assert b2.decisions == 3


# ----------------------------------------------------------------------------- MOOSDB late
def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_a_bridge_started_before_its_moosdb_waits_for_it_and_says_so(tmp_path, caplog):
    port = _free_port()
    m = _mission(tmp_path, {("vehicles", "abe"): {"host": "127.0.0.1", "port": port}, ("mission", "start_time"): "auto"})
    b = Backseat(m, "abe", client=MOOSClient("channel_bridge", "127.0.0.1", port, timeout_s=2.0))
    db = StandInDB(port)
    timer = threading.Timer(1.2, db.start)
    timer.start()
    try:
        with caplog.at_level(logging.WARNING, logger="bridge.moos"):
            b.start()
        b.step()
        assert b.client.connected and b.log is not None
        said = [r.getMessage() for r in caplog.records if "is the MOOSDB up" in r.getMessage()]
        assert said and f"127.0.0.1:{port}" in said[0]
    finally:
        timer.join()
        b.close()
        db.stop()


def test_connect_retrying_backs_off_gives_up_when_told_and_ctrl_c_exits_the_cli_cleanly(tmp_path, monkeypatch,
                                                                                       capsys):
    waits = []
    c = MOOSClient("x", "127.0.0.1", _free_port(), timeout_s=0.5)
    with pytest.raises(MOOSError, match="gave up"):
        connect_retrying(c, backoff_s=0.5, max_backoff_s=2.0, max_wait_s=3.5, sleep=waits.append,
                         monotonic=lambda: sum(waits))
    assert waits == [0.5, 1.0, 2.0]
    toml = tmp_path / "m.toml"
    d = EXAMPLE.read_text().replace('log_dir = "bridge_logs"', f'log_dir = "{tmp_path / "logs"}"')
    assert "port = 9000" in d
    toml.write_text(d.replace("port = 9000", f"port = {_free_port()}"))

    def interrupted(_s):
        raise KeyboardInterrupt

    monkeypatch.setattr("bridge.client.time.sleep", interrupted)
    assert cli.main(["--mission", str(toml), "--vehicle", "abe"]) == 0
    assert "interrupted (Ctrl-C) before the MOOSDB answered" in capsys.readouterr().out


# ----------------------------------------------------------------------------- bad input, logs
def test_garbage_and_out_of_range_on_every_input_variable_is_refused_counted_and_clipped(tmp_path, caplog):
    b, c = _bridge(tmp_path)
    huge = "x" * 200_000
    with caplog.at_level(logging.WARNING):
        for k in INPUTS:
            for v in (huge, float("nan"), float("inf"), b"\x00\xff"):
                c.mail(k, v)
        for v in (1e9, -5.0, 0.1, 1e12):                 # mm: 1,000 km, negative, 0.1 mm, beyond any sonar
            c.mail("PING_DISTANCE", v)
            c.mail("PING_CONFIDENCE", 100.0)
        for k in ("CHANNEL_MSG", "NODE_REPORT"):
            c.mail(k, huge)
            c.mail(k, 3.5)
        b.step()
    assert b.ignored == 4 * len(INPUTS) and b.out_of_range == 4
    assert b.onboard.view.n_samples == 0 and not b.nav
    lines = b.log_path.read_text().splitlines()
    assert max(map(len, lines)) < 400
    assert max(len(r.getMessage()) for r in caplog.records) < 400
    assert ",0" in b.log_path.read_text() and "characters)" in b.log_path.read_text()   # how long it was
    status = c.posted("CHANNEL_BRIDGE_STATUS")
    b.step()
    b._status(0.0, "running")
    assert "ignored=24,out_of_range=4" in c.posted("CHANNEL_BRIDGE_STATUS")[-1] and status


def test_a_ping_in_range_is_a_sounding_and_the_range_is_a_mission_setting(tmp_path):
    b, c = _bridge(tmp_path, {("sonar", "max_range_m"): 5.0})
    x, y = b.centre(*b.start_pose()[:2])
    _nav(c, x, y, t=T0 + 1.0)
    c.mail("PING_DISTANCE", 4000.0, T0 + 1.0)
    c.mail("PING_CONFIDENCE", 100.0, T0 + 1.0)
    c.mail("PING_DISTANCE", 6000.0, T0 + 1.0 + 1e-3)      # 6 m: beyond this mission's 5 m
    c.mail("PING_CONFIDENCE", 100.0, T0 + 1.0 + 1e-3)
    b.step()
    assert b.onboard.view.n_samples == 1 and b.out_of_range == 1
    for bad, what in (({("sonar", "max_range_m"): 0.2}, "sonar.max_range_m"),
                      ({("sonar", "min_range_m"): -1.0}, "sonar.min_range_m")):
        with pytest.raises(MissionError, match=what):
            _mission(tmp_path, bad)


def test_a_long_hold_posts_and_warns_once_and_repeats_the_age_rarely(tmp_path, caplog):
    b, c = _bridge(tmp_path)
    with caplog.at_level(logging.INFO, logger="bridge.backseat"):
        for _ in range(1200):                             # 600 mission seconds of stale nav at 2 steps/s
            c.t += 0.5
            b.step()
    status = [s for s in c.posted("CHANNEL_BRIDGE_STATUS") if "state=hold" in s]
    assert 1 <= len(status) <= 600 / HOLD_REPEAT_S + 2
    assert status[0].endswith('hold="stale nav 5.5 s old, sonar 5.5 s old"') and "575.5 s old" in status[-1]
    assert c.posted("STATION_KEEP").count("true") == 1
    warns = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warns) == 1 and "HOLD" in warns[0].getMessage()
    kinds = [r["k"] for r in read_log(b.log_path)["records"]]
    assert kinds.count("hold") == 1 and len([k for k in kinds if k != "epoch"]) < 6   # epochs: one per map round


def test_garbage_at_10_hz_warns_rarely(tmp_path, caplog):
    b, c = _bridge(tmp_path)
    with caplog.at_level(logging.WARNING, logger="bridge.backseat"):
        for _ in range(1000):
            c.mail("NAV_X", "junk")
            b.step()
    assert b.ignored == 1000
    assert 3 <= len([r for r in caplog.records if "ignored NAV_X" in r.getMessage()]) <= 3 + 10


# ----------------------------------------------------------------------------- the command line
def test_simulate_prints_a_summary_logs_under_runs_and_json_on_request(tmp_path, monkeypatch, capsys):
    import bridge.fleet

    toml = _tiny_mission(tmp_path)
    runs = []

    def recorded(*a, **k):
        runs.append((k["log_dir"], run_fleet(*a, **k)))
        return runs[-1][1]

    monkeypatch.setattr(bridge.fleet, "run_fleet", recorded)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["--simulate", str(toml), "--lockstep", "--warp", "10", "--budget", "60"]) == 0
    out = capsys.readouterr().out
    assert "channel found by" in out and "valid against the truth" in out and "{" not in out
    assert len(out.splitlines()) <= 8
    assert len(list(Path(tmp_path, "runs").glob("bridge-tiny-*/*.jsonl"))) == 2      # not beside the mission
    # --json: the whole result (the same run, not simulated again)
    monkeypatch.setattr(bridge.fleet, "run_fleet", lambda *a, **k: runs.append((k["log_dir"], runs[0][1])) or runs[0][1])
    assert cli.main(["--simulate", str(toml), "--json", "--log-dir", str(tmp_path / "j")]) == 0
    out = capsys.readouterr().out
    assert '"found": true' in out and '"restarts": []' in out and runs[-1][0] == (tmp_path / "j").resolve()


def test_the_docs_bhv_block_starts_the_waypoint_behaviour_with_no_helm_warning():
    # BHV_Waypoint (moos-ivp lib_behaviors-marine/BHV_Waypoint.cpp) posts "No waypts given. Set val to
    # empty if intentional" unless points/point is "empty" or "start"; with "0,0" it stayed up all mission.
    text = (Path(__file__).resolve().parents[1] / "docs" / "bridge.md").read_text()
    block = text[text.index("Behavior = BHV_Waypoint"):]
    block = block[:block.index("}")]
    points = [ln.split("=", 1)[1].split("//")[0].strip() for ln in block.splitlines() if ln.strip().startswith("points")]
    assert points == ["empty"]
    assert "updates        = WPT_UPDATE" in block and "perpetual      = true" in block
