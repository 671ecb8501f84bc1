"""The backseat loop with a scripted MOOS client: soundings, waypoints, holds, fence, log, resume, replay."""

import json

import numpy as np
import pytest
from bridge_fixtures import T0, FakeClient, _bridge, _mission, _nav

from bridge.backseat import FOUND_TOPIC, Backseat
from bridge.safety import inside_polygon, read_log, replay
from channel_env.onboard import codec, payloads


def test_start_posts_the_start_cell_and_releases_the_hold(tmp_path):
    b, c = _bridge(tmp_path)
    assert set(c.regs) >= {"NAV_X", "NAV_Y", "PING_DISTANCE", "PING_CONFIDENCE", "CHANNEL_MSG", "NODE_REPORT"}
    x, y = b.centre(*b.start_pose()[:2])
    assert c.posted("WPT_UPDATE") == [f"points=pts={{{x:.2f},{y:.2f}}}#speed=2.4"]
    assert c.posted("STATION_KEEP") == ["false"]
    assert c.posted("DEPLOY") == []                       # arming is off in the example


def test_soundings_depth_from_mm_plus_draft_at_the_interpolated_position(tmp_path):
    b, c = _bridge(tmp_path)
    x, y = b.centre(*b.start_pose()[:2])
    _nav(c, x, y, t=T0 + 1.0)
    _nav(c, x, y - 10.0, t=T0 + 2.0)
    c.mail("PING_DISTANCE", 6096.0, T0 + 1.5)             # 20 ft of range
    c.mail("PING_CONFIDENCE", 100.0, T0 + 1.5)
    c.mail("PING_DISTANCE", 3048.0, T0 + 1.9)
    c.mail("PING_CONFIDENCE", 50.0, T0 + 1.9)             # low confidence: logged, not accepted
    c.t = T0 + 2.0
    b.step()
    s = [r for r in read_log(b.log_path)["records"] if r["k"] == "s"]
    assert [r["d"] for r in s] == [pytest.approx(20.5), pytest.approx(10.5)]    # + draft 0.5 ft
    assert s[0]["y"] == pytest.approx(y - 5.0, abs=1e-3) and s[0]["t"] == pytest.approx(1.5)   # logged to the mm
    assert b.onboard.view.n_samples == 1


def test_garbled_and_non_finite_values_are_logged_and_ignored(tmp_path):
    b, c = _bridge(tmp_path)
    c.mail("NAV_X", "twelve")
    c.mail("NAV_Y", float("nan"))
    c.mail("PING_DISTANCE", -5.0)
    c.mail("CHANNEL_MSG", "CE1|ben|all|mdkc|0|0/1|zz|!!")
    b.step()
    ign = [r for r in read_log(b.log_path)["records"] if r["k"] == "ignored"]
    assert [r["what"] for r in ign] == ["NAV_X", "NAV_Y", "PING_DISTANCE"]
    assert b.radio.counts["garbled"] == 1 and not b.nav


def test_stale_navigation_holds_and_says_so_then_resumes(tmp_path):
    b, c = _bridge(tmp_path)
    x, y = b.centre(*b.start_pose()[:2])
    c.t = T0 + 6.0                                        # > nav_max_age_s (5) since the start
    b.step()
    assert c.posted("STATION_KEEP")[-1] == "true"
    assert "stale nav" in c.posted("CHANNEL_BRIDGE_STATUS")[-1]
    _nav(c, x + 30, y)
    c.mail("PING_DISTANCE", 3000.0)
    c.mail("PING_CONFIDENCE", 100.0)
    b.step()
    assert c.posted("STATION_KEEP")[-1] == "false"
    kinds = [r["k"] for r in read_log(b.log_path)["records"]]
    assert "hold" in kinds and "resume" in kinds


def _arrive(b, c):
    r, col, _ = b.target
    x, y = b.centre(r, col)
    _nav(c, x, y)
    c.mail("PING_DISTANCE", 3000.0)
    c.mail("PING_CONFIDENCE", 100.0)
    b.step()
    c.t += 0.5


def test_decides_at_each_cell_and_posts_only_changes(tmp_path):
    b, c = _bridge(tmp_path)
    _arrive(b, c)                                       # at the start cell: first decision
    assert b.decisions == 1
    posted = c.posted("WPT_UPDATE")
    assert len(posted) == 2
    r0, c0, _ = b.start_pose()
    r1, c1, h1 = b.target
    assert max(abs(r1 - r0), abs(c1 - c0)) == 1 and h1 in (3, 4, 5)      # ahead-right/ahead/ahead-left
    x, y = b.centre(r1, c1)
    _nav(c, x, y + 15.0)                                # still 15 m short: no decision, no re-post
    b.step()
    assert b.decisions == 1 and len(c.posted("WPT_UPDATE")) == 2
    _arrive(b, c)
    assert b.decisions == 2 and len(c.posted("WPT_UPDATE")) == 3
    dec = [r for r in read_log(b.log_path)["records"] if r["k"] == "decide"]
    assert dec[1]["cell"] == [r1, c1] and dec[1]["heading"] == h1       # heading = the last commanded move


def test_never_a_waypoint_outside_the_survey_polygon(tmp_path):
    # the grid is the test-straight map; the polygon keeps only its top row (centres at y = 140 m)
    b, c = _bridge(tmp_path, {("survey", "scenario"): "test-straight", ("survey", "polygon_latlon"): None,
                                ("survey", "cell_size_m"): None,
                                ("survey", "polygon_xy_m"): [[-100, 150], [100, 150], [100, 130], [-100, 130]]})
    for _ in range(4):
        if b.done_reason:
            break
        _arrive(b, c)
    assert b.done_reason is not None and "outside the survey polygon" in b.done_reason
    pts = [tuple(map(float, s.split("{")[1].split("}")[0].split(","))) for s in c.posted("WPT_UPDATE")]
    assert inside_polygon(np.array(pts), b.mission.polygon_xy_m).all()
    assert c.posted("STATION_KEEP")[-1] == "true"


def test_a_teammate_s_channel_holds_the_vehicle(tmp_path):
    b, c = _bridge(tmp_path)
    cells = [(r, 7) for r in range(15)]
    pl = payloads.pack({"cells": np.asarray(cells, np.int32).ravel()}, {"cells": "i4"})
    for ch in codec.encode("ben", FOUND_TOPIC, pl, 0):
        c.mail("CHANNEL_MSG", ch)
    b.step()
    assert b.done_reason == "channel found by ben" and b.channel == cells
    assert c.posted("STATION_KEEP")[-1] == "true"


def test_time_limit_holds(tmp_path):
    b, c = _bridge(tmp_path, {("mission", "max_time_s"): 10.0})
    c.t = T0 + 11.0
    b.step()
    assert b.done_reason == "max_time" and c.posted("STATION_KEEP")[-1] == "true"


def test_arming_posts_deploy_and_both_override_spellings(tmp_path):
    _, c = _bridge(tmp_path, {("arming", "deploy"): True, ("arming", "manual_override"): True})
    assert c.posted("DEPLOY") == ["true"]
    assert c.posted("MOOS_MANUAL_OVERRIDE") == ["false"] and c.posted("MOOS_MANUAL_OVERIDE") == ["false"]


def test_restart_resumes_from_the_log_and_the_log_replays(tmp_path):
    b, c = _bridge(tmp_path)
    for _ in range(3):
        _arrive(b, c)
    n_own, target, t_now = b.onboard.view.n_samples, b.target, c.t
    b.close()                                           # "crash": a new process reads the log
    lines = b.log_path.read_text().splitlines()
    assert all(json.loads(ln) for ln in lines)          # every record is whole on disk
    c2 = FakeClient(t_now + 1.0)
    b2 = Backseat(_mission(tmp_path, {("mission", "start_time"): "auto"}), "abe", client=c2)
    b2.start()
    assert b2.t0 == T0                                  # the mission clock of the log, not a new one
    assert b2.target == target and b2.onboard.view.n_samples == n_own
    assert c2.posted("WPT_UPDATE")[-1] == c.posted("WPT_UPDATE")[-1]
    b2.close()
    m = b2.mission
    frames = list(replay({"abe": b2.log_path}, m.bathymetry, m.geometry.threshold_ft, every_s=1.0))
    assert frames and frames[-1][1].ndim == 3 and frames[-1][1].shape[2] == 3


def test_a_new_mission_sets_the_old_log_aside_and_a_fresh_run_reads_only_its_own(tmp_path):
    # A second run with resume=False (channel-bridge --no-resume, the simulated fleet) used to append to
    # the first run's log, so the log's first start / channel records were the old run's.
    b, c = _bridge(tmp_path)
    _arrive(b, c)
    first = b.log_path.read_text()
    b.close()
    c2 = FakeClient(T0 + 500.0)
    b2 = Backseat(_mission(tmp_path), "abe", client=c2, resume=False)
    b2.start()
    b2.close()
    kept = b2.log_path.with_name(b2.log_path.stem + ".1.jsonl")
    assert kept.read_text() == first                      # nothing lost
    recs = read_log(b2.log_path)["records"]
    assert [r["k"] for r in recs].count("start") == 1 and read_log(b2.log_path)["last_target"] is None
    b3 = Backseat(_mission(tmp_path), "abe", client=FakeClient(T0 + 900.0), resume=False)
    b3.start()
    b3.close()
    assert b2.log_path.with_name(b2.log_path.stem + ".2.jsonl").exists() and kept.read_text() == first
