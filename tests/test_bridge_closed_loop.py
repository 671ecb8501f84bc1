"""Closed loop over the MOOS protocol: simulated Herons + bridges + stand-in MOOSDBs + node comms.

Small maps and a wall-time budget per run. The runs whose outcome is compared (with the env, with a
mission time) are in lockstep (``run_fleet(lockstep=True)``: one thread, a stepped clock), so they
repeat exactly however loaded the machine is: in warped real time, the env comparison once landed
two map rounds late on a CI machine with no stall. One run is in real time, threads and all, and
stops its own process for 3 s on purpose: the fleet's :class:`~bridge.fleet.SimClock` absorbs it.
"""

import copy
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bridge.fleet import run_fleet
from bridge.mission_file import load_mission, parse_mission, tomllib
from channel_env.bathymetry import Bathymetry
from channel_env.loaders.arrays import save_npz

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bridge" / "three_herons.toml"
WARP = 10.0


def _sim_settings(m):
    m.cfg = copy.deepcopy(m.cfg)
    m.cfg["motion"]["lead_distance_m"] = 10.0           # one loop is ~0.5-1 mission second at warp 10-20
    m.cfg["safety"]["nav_max_age_s"] = m.cfg["safety"]["sonar_max_age_s"] = 15.0
    return m


def _pause_this_process(after_s: float, for_s: float) -> subprocess.Popen:
    """A child that stops this whole process (every thread) for ``for_s`` s after ``after_s`` s: the
    stall a paused VM or a starved CI runner gives."""
    pid = os.getpid()
    return subprocess.Popen(["sh", "-c", f"sleep {after_s}; kill -STOP {pid}; sleep {for_s}; kill -CONT {pid}"])


def test_three_herons_find_the_channel_like_the_env(tmp_path):
    import channel_env
    from agents import run_episode

    m = _sim_settings(load_mission(EXAMPLE))
    r = run_fleet(m, time_warp=WARP, wall_budget_s=120.0, log_dir=tmp_path / "a", lockstep=True)
    assert r.errors == [] and r.lockstep
    assert r.found and r.valid and r.found_by in m.names
    assert set(r.reasons.values()) <= {"channel found", f"channel found by {r.found_by}"}
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=3, estimator="exact_gp",
                                   max_time_s=m.cfg["mission"]["max_time_s"])
    e = run_episode(env, "pbacs", seed=m.cfg["mission"]["seed"])
    # map epochs come every 40 s: the bridge may land one epoch later than the env, not more
    assert abs(r.mission_time_s - e.mission_time_s) <= 41.0
    assert r.comms["delivered"] > 0 and r.comms["dropped_length"] == 0
    # the next waypoint goes out before the capture radius: the Herons barely ever wait at a point
    assert r.capture_idle_s < 0.1 * 3 * r.mission_time_s
    # lockstep repeats exactly: the same mission and seed give the same run
    r2 = run_fleet(m, time_warp=WARP, wall_budget_s=120.0, log_dir=tmp_path / "b", lockstep=True)
    assert (r2.mission_time_s, r2.channel, r2.decisions, r2.bytes, r2.distance_m, r2.comms) == \
        (r.mission_time_s, r.channel, r.decisions, r.bytes, r.distance_m, r.comms)


def test_a_stall_of_the_whole_process_is_absorbed(tmp_path):
    # A stall of the whole process mid-mission (CI once had one of 5 s): with MOOS time taken from the
    # wall clock the Herons jumped 50 mission seconds ahead of their bridges, every bridge held on stale
    # NAV / sonar and the find came two map rounds late, every time. The fleet's SimClock pauses with
    # the process, so no bridge goes stale and the fleet finds a valid channel. (Its time is compared with
    # the env's by the lockstep test above.) This is the one real-time run: threads, warped wall clock.
    m = _sim_settings(load_mission(EXAMPLE))
    # 3 s (30 mission seconds, twice the stale-data age): long enough to go stale without the SimClock,
    # short of the MOOS clients' 5 s socket timeout (a stall past it is a reconnect, another test's matter)
    pauser = _pause_this_process(8.0, 3.0)
    r = run_fleet(m, time_warp=WARP, wall_budget_s=120.0, log_dir=tmp_path)
    pauser.wait(5.0)
    assert not r.lockstep and r.stalled_wall_s >= 2.0
    assert r.errors == [] and r.found and r.valid
    assert set(r.reasons.values()) <= {"channel found", f"channel found by {r.found_by}"}


def _tiny_map(path):
    rows, cols, cs = 8, 6, 10.0
    depth = np.full((rows, cols), 10.0)
    depth[:, 4] = 24.0
    b = Bathymetry(depth, cs, origin_xy_m=(-30.0, 40.0), threshold_ft=20.0, name="tiny")
    save_npz(b, path)
    return b


def test_range_limited_radio_drops_and_the_fleet_still_finishes(tmp_path):
    truth = _tiny_map(tmp_path / "tiny.npz")
    d = tomllib.loads(EXAMPLE.read_text())
    d["survey"] = {"prior": str(tmp_path / "tiny.npz")}
    d["fleet"]["names"] = ["abe", "ben"]
    d["policy"]["name"] = "lawnmower"
    d["onboard"].update(estimator="cell_kalman", map_period_s=20.0)
    d["sim"].update(truth=None, comms_range_m=35.0)
    d["motion"]["lead_distance_m"] = 6.0
    d["mission"]["max_time_s"] = 900.0
    m = _sim_settings(parse_mission(d))
    m.cfg["motion"]["lead_distance_m"] = 6.0
    r = run_fleet(m, truth=truth, time_warp=WARP, wall_budget_s=120.0, log_dir=tmp_path / "logs", lockstep=True)
    assert r.errors == []
    assert r.found and r.valid
    assert r.comms["dropped_range"] > 0                 # the map is 60 x 80 m, the range 35 m
    # The finder re-broadcasts while it holds, so the other hears it once it passes within range (in
    # real time at a 25 m range and warp 20 this once hung on a loaded CI machine; lockstep repeats).
    assert set(r.reasons.values()) == {"channel found", f"channel found by {r.found_by}"}


def test_bridge_imports_load_no_pettingzoo_and_no_simulator():
    # The bridge imports channel_env.onboard and agents, never the simulator or the PettingZoo layer
    import subprocess
    import sys

    code = ("import sys, bridge.backseat, bridge.cli, bridge.client, bridge.node_messages, bridge.mission_file,"
            " bridge.safety, bridge.policy_loader;"
            "bad = [m for m in sys.modules if m.split('.')[0] == 'pettingzoo' or m.startswith('channel_env.sim')"
            " or m == 'channel_env.channel_search'];"
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[1], timeout=120)
    assert r.returncode == 0, f"the bridge's imports loaded {r.stdout.strip()}"


def test_sim_clock_counts_a_stall_as_its_cap_and_ignores_wall_clock_steps():
    from bridge.fleet import SimClock

    mono = iter([100.0, 100.1, 100.3, 107.3, 107.4]).__next__
    c = SimClock(0.5, start=1000.0, monotonic=mono)          # reads 100.0 at construction
    assert c() == pytest.approx(1000.1)
    assert c() == pytest.approx(1000.3)
    assert c() == pytest.approx(1000.8)                      # a 7 s gap counts as 0.5 s
    assert c.stalled_s == pytest.approx(6.5)
    assert c() == pytest.approx(1000.9)
    with pytest.raises(ValueError, match="max_gap_s"):
        SimClock(0.0)


def test_stepped_clock_moves_only_when_advanced_and_lockstep_refuses_a_real_moosdb():
    from bridge.fleet import SteppedClock

    c = SteppedClock(start=100.0)
    assert c() == c() == 100.0
    c.advance(0.02)
    c.advance(0.02)
    assert c() == pytest.approx(100.04) and c.rounds == 2
    with pytest.raises(ValueError, match="one step"):
        c.advance(0.05)
    with pytest.raises(ValueError, match="dt_s"):
        SteppedClock().advance(0.0)
    with pytest.raises(ValueError, match="lockstep needs the stand-in"):
        run_fleet(load_mission(EXAMPLE), lockstep=True, moosdb="/nonexistent/MOOSDB")


def test_lockstep_reports_an_error_naming_the_vehicle_and_stops(tmp_path, monkeypatch):
    from bridge import backseat

    step = backseat.Backseat.step

    def failing(self):
        if self.name == "ben" and self.decisions >= 2:
            raise RuntimeError("sonar driver gone")
        return step(self)

    monkeypatch.setattr(backseat.Backseat, "step", failing)
    m = _sim_settings(load_mission(EXAMPLE))
    r = run_fleet(m, time_warp=WARP, wall_budget_s=60.0, log_dir=tmp_path, lockstep=True)
    assert r.errors == ["bridge ben: RuntimeError: sonar driver gone"]
    assert r.reasons["ben"] == "error" and not r.found
