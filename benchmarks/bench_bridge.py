"""The hardware bridge against the env: mission time and channel found for the same map, policy and
seed, plus the bridge's per-message overheads and MOOS round trips.

Usage: ``python benchmarks/bench_bridge.py [--mission examples/bridge/three_herons.toml]
[--policies pbacs ucb lawnmower] [--seeds 0 1] [--warp 20] [--lockstep] [--wire]``. For each (policy, seed) the
env runs the mission's map (``sim.truth``), vehicle count, estimator, speed and time limit with
``agents.run_episode``; then the bridge runs it closed loop (``bridge.fleet.run_fleet``: stand-in
MOOSDBs, simulated Herons, one bridge per vehicle, all over the MOOS wire protocol, at ``--warp``).
With the simulation settings of ``examples/bridge/run_three_herons.py``: lead distance 10 m, stale
ages 15 s. ``--wire`` adds the codec and round-trip figures. One process; the bridges and Herons
run in threads, or with ``--lockstep`` in one thread on a stepped clock (reproducible).

``--spread N [--moosdb PATH]``: the first policy and seed run N times in real time (threads; with
``--moosdb`` against real MOOSDB processes) and once in lockstep, printing every run's mission time,
messages, decisions, mean bridge step, the wall time the SimClock absorbed and the Herons' wait at a
point, then the spread (min / median / max): what real time changes from run to run.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]


def compare(mission_path, policies, seeds, warp, lockstep=False):
    import channel_env
    from agents import run_episode
    from bridge.fleet import run_fleet
    from bridge.mission_file import load_mission

    base = load_mission(mission_path)
    cfg = base.cfg
    print(f"mission {mission_path}: map {cfg['sim']['truth']}, {len(base.names)} vehicles, estimator "
          f"{cfg['onboard']['estimator']}, speed {cfg['motion']['speed_mps']} m/s, warp {warp:g}, lead 10 m"
          + (", lockstep" if lockstep else ", real time (threads)"))
    print(f"{'policy':10s} {'seed':>4s} | {'env t_s':>8s} {'found':>5s} {'valid':>5s} {'msgs':>5s} {'kB':>6s} | "
          f"{'bridge t_s':>10s} {'found':>5s} {'valid':>5s} {'msgs':>5s} {'kB':>6s} {'same ch':>7s} "
          f"{'wall_s':>6s} {'step_ms':>7s} {'idle_s':>6s}")
    for pol in policies:
        for seed in seeds:
            env = channel_env.parallel_env(scenario=cfg["sim"]["truth"], n_vehicles=len(base.names),
                                           estimator=cfg["onboard"]["estimator"], speed_mps=cfg["motion"]["speed_mps"],
                                           max_time_s=cfg["mission"]["max_time_s"])
            e = run_episode(env, pol, seed=seed)
            m = copy.copy(base)
            m.cfg = copy.deepcopy(cfg)
            m.cfg["policy"]["name"] = pol
            m.cfg["motion"]["lead_distance_m"] = 10.0
            m.cfg["safety"]["nav_max_age_s"] = m.cfg["safety"]["sonar_max_age_s"] = 15.0
            r = run_fleet(m, time_warp=warp, seed=seed, wall_budget_s=600.0,
                          log_dir=tempfile.mkdtemp(prefix="bench_bridge_"), lockstep=lockstep)
            same = "yes" if r.channel == [tuple(c) for c in e.channel] else "no"
            print(f"{pol:10s} {seed:4d} | {e.mission_time_s:8.1f} {e.found!s:>5s} {e.valid!s:>5s} {e.messages:5d} "
                  f"{e.bytes / 1e3:6.1f} | {r.mission_time_s:10.1f} {r.found!s:>5s} {r.valid!s:>5s} {r.messages:5d} "
                  f"{r.bytes / 1e3:6.1f} {same:>7s} {r.wall_s:6.1f} {r.step_ms:7.2f} {r.capture_idle_s:6.1f}"
                  + (f"  errors {r.errors}" if r.errors else ""))


def spread(mission_path, policy, seed, warp, n, moosdb=None):
    from bridge.fleet import run_fleet
    from bridge.mission_file import load_mission

    m = load_mission(mission_path)
    m.cfg = copy.deepcopy(m.cfg)
    m.cfg["policy"]["name"] = policy
    m.cfg["motion"]["lead_distance_m"] = 10.0
    m.cfg["safety"]["nav_max_age_s"] = m.cfg["safety"]["sonar_max_age_s"] = 15.0
    print(f"spread: {policy}, seed {seed}, warp {warp:g}, lead 10 m, stale ages 15 s, NAV_* stamped apart "
          f"(jitter 0.05 s), {'real MOOSDB ' + moosdb if moosdb else 'stand-in MOOSDBs'}; load "
          f"{os.getloadavg()[0]:.1f} at the start")
    print(f"{'run':>8s} {'t_s':>7s} {'valid':>5s} {'by':>4s} {'msgs':>5s} {'dec':>4s} {'step_ms':>7s} "
          f"{'stalled_s':>9s} {'idle_s':>6s} {'wall_s':>6s}")
    times = []
    for k in range(n + 1):
        lock = k == n and moosdb is None
        if k == n and not lock:
            break
        r = run_fleet(m, time_warp=warp, seed=seed, wall_budget_s=600.0, moosdb=None if lock else moosdb,
                      log_dir=tempfile.mkdtemp(prefix="bench_bridge_"), lockstep=lock)
        if not lock:
            times.append(r.mission_time_s)
        print(f"{'lockstep' if lock else k + 1:>8} {r.mission_time_s:7.1f} {r.valid!s:>5s} {str(r.found_by):>4s} "
              f"{r.messages:5d} {r.decisions:4d} {r.step_ms:7.2f} {r.stalled_wall_s:9.2f} {r.capture_idle_s:6.1f} "
              f"{r.wall_s:6.1f}" + (f"  errors {r.errors}" if r.errors else ""))
    if times:
        print(f"real time, {len(times)} runs: mission time min {min(times):.1f} / median "
              f"{statistics.median(times):.1f} / max {max(times):.1f} s; load {os.getloadavg()[0]:.1f} at the end")


def wire_figures():
    from bridge import wire
    from bridge.client import MOOSClient
    from bridge.node_messages import format_spec, spec_overhead
    from bridge.standin_db import StandInDB
    from channel_env.onboard import codec

    print("\nper-message overheads")
    m = wire.notify("NODE_MESSAGE_LOCAL", "x" * 1000, 1.7e9, "channel_bridge", 7)
    print(f"  MOOS NOTIFY of a string: 54 B + key + source + value = {len(wire.encode_message(m)) - 1000} B "
          f"around a 1000-character value; packet header 9 B")
    ov = spec_overhead("abe", "CHANNEL_MSG")
    print(f"  NODE_MESSAGE spec around a chunk (src abe, var CHANNEL_MSG): {ov} characters "
          f"(chunks of {1000 - ov} for max_msg_length 1000)")
    for cells in (150, 950):
        payload = 74 + 8 * cells + (cells + 7) // 8      # channel_env.onboard.fusion.mdkc's message
        chunks = codec.encode("abe", "mdkc", bytes(payload), 1, None, 1000 - ov)
        spec = sum(len(format_spec("abe", "all", "CHANNEL_MSG", c)) for c in chunks)
        moos = sum(len(wire.encode_message(wire.notify("NODE_MESSAGE_LOCAL", format_spec("abe", "all", "CHANNEL_MSG", c),
                                                       1.7e9, "channel_bridge", 1))) for c in chunks)
        print(f"  mdkc map of {cells} cells: payload {payload} B -> {len(chunks)} chunks, {codec.wire_bytes(chunks)} "
              f"chunk B, {spec} spec chars, {moos} B of MOOS messages (+{100 * (moos / payload - 1):.0f} % over the payload)")
    enc = [wire.notify(f"V{i}", float(i), 1.7e9, "me", i) for i in range(100)]
    raw = wire.encode_packet(enc)
    t0 = time.perf_counter()
    for _ in range(200):
        wire.encode_packet(enc)
    t1 = time.perf_counter()
    for _ in range(200):
        wire.decode_packet(raw)
    t2 = time.perf_counter()
    print(f"  codec: encode {1e6 * (t1 - t0) / 20000:.1f} us / message, decode {1e6 * (t2 - t1) / 20000:.1f} us / message")
    db = StandInDB()
    port = db.start()
    c = MOOSClient("bench", "127.0.0.1", port)
    c.connect()
    c.register("X")
    c.exchange()
    rtt = []
    for i in range(300):
        c.notify("X", float(i))
        t = time.perf_counter()
        c.exchange()
        rtt.append(time.perf_counter() - t)
    c.close()
    db.stop()
    print(f"  round trip (one NOTIFY, its mail back) through the stand-in on loopback: median "
          f"{1e3 * statistics.median(rtt):.2f} ms, p95 {1e3 * sorted(rtt)[int(0.95 * len(rtt))]:.2f} ms")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mission", default=str(ROOT / "examples" / "bridge" / "three_herons.toml"))
    p.add_argument("--policies", nargs="+", default=["pbacs", "ucb", "lawnmower"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--warp", type=float, default=20.0)
    p.add_argument("--lockstep", action="store_true", help="one thread on a stepped clock (reproducible)")
    p.add_argument("--wire", action="store_true", help="also print codec / round-trip figures")
    p.add_argument("--spread", type=int, metavar="N", help="N real-time runs of the first policy and seed, and "
                   "one in lockstep: the run-to-run spread")
    p.add_argument("--moosdb", metavar="PATH", help="--spread: real MOOSDB processes (loopback)")
    a = p.parse_args()
    if a.spread:
        spread(a.mission, a.policies[0], a.seeds[0], a.warp, a.spread, a.moosdb)
        return
    compare(a.mission, a.policies, a.seeds, a.warp, a.lockstep)
    if a.wire:
        wire_figures()


if __name__ == "__main__":
    main()
