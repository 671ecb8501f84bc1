"""Three simulated Herons + three bridges, closed loop over the MOOS protocol, on one machine.

Each vehicle gets its own stand-in MOOSDB (loopback), a simulated Heron (kinematics following the
posted waypoints, soundings from the ``sim.truth`` map, NAV_* out) and a bridge running the mission's
policy; uFldNodeComms is stood in for with a range limit. Then the env runs the same map, policy and
seed, for comparison, and the logs replay into the env's renderer.

    python examples/bridge/run_three_herons.py [--warp 20] [--budget 300] [--lockstep] [--out replay.png]

``--lockstep`` drives the fleet from one thread on a stepped clock: the run repeats exactly on any
machine (in real time a loaded machine can land the find a map round or two late).
"""

import argparse
import copy
import tempfile
from pathlib import Path

from bridge.fleet import run_fleet
from bridge.mission_file import load_mission
from bridge.safety import replay

HERE = Path(__file__).parent


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mission", default=str(HERE / "three_herons.toml"))
    p.add_argument("--warp", type=float, default=20.0, help="MOOSTimeWarp of the simulation (20)")
    p.add_argument("--budget", type=float, default=300.0, help="wall-clock seconds (300)")
    p.add_argument("--lockstep", action="store_true", help="one thread, a stepped clock: a reproducible run")
    p.add_argument("--out", default="three_herons_replay.png")
    a = p.parse_args()
    m = load_mission(a.mission)
    m.cfg = copy.deepcopy(m.cfg)
    # The real mission posts the next cell 8 m ahead and holds on 5 s stale data (MOOS seconds); at a
    # time warp of 20 on a shared machine one loop is ~1 mission second, so give both room.
    m.cfg["motion"]["lead_distance_m"] = 10.0
    m.cfg["safety"]["nav_max_age_s"] = m.cfg["safety"]["sonar_max_age_s"] = 15.0
    logs = Path(tempfile.mkdtemp(prefix="bridge_logs_"))
    r = run_fleet(m, time_warp=a.warp, wall_budget_s=a.budget, log_dir=logs, lockstep=a.lockstep)
    print(f"bridge: found={r.found} valid={r.valid} mission_time={r.mission_time_s:.1f} s by {r.found_by} "
          f"decisions={r.decisions} messages={r.messages} ({r.chunks} chunks, {r.bytes} B) wall={r.wall_s:.1f} s "
          f"(warp {r.time_warp:g}{', lockstep' if r.lockstep else ''}); capture idle {r.capture_idle_s:.1f} s; errors {r.errors}")
    import channel_env
    from agents import run_episode

    env = channel_env.parallel_env(scenario=m.cfg["sim"]["truth"], n_vehicles=len(m.names),
                                   estimator=m.cfg["onboard"]["estimator"], speed_mps=m.cfg["motion"]["speed_mps"],
                                   max_time_s=m.cfg["mission"]["max_time_s"])
    e = run_episode(env, m.cfg["policy"]["name"], seed=m.cfg["mission"]["seed"])
    print(f"env:    found={e.found} valid={e.valid} mission_time={e.mission_time_s:.1f} s decisions={e.decisions} "
          f"messages={e.messages} ({e.bytes} B)")
    from bridge.fleet import truth_of

    frames = list(replay(r.logs, m.bathymetry, m.geometry.threshold_ft, truth=truth_of(m)))
    import matplotlib.image

    matplotlib.image.imsave(a.out, frames[-1][1])
    print(f"replay: {len(frames)} frames, last at {frames[-1][0]:.1f} s -> {a.out}")


if __name__ == "__main__":
    main()
