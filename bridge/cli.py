"""``channel-bridge``: run, check, simulate or replay a bridge mission.

::

    channel-bridge --mission mission.toml --vehicle abe     # on abe's backseat computer
    channel-bridge --check mission.toml                     # validate, connect to nothing
    channel-bridge --simulate mission.toml [--warp 20]      # simulated Herons + bridges, one machine
    channel-bridge --simulate mission.toml --lockstep       # the same, reproducible (a stepped clock)
    channel-bridge --simulate mission.toml --lockstep --restart abe=100   # abe's bridge killed, resumed
    channel-bridge --replay mission.toml LOG... --out f.png # logs -> the env's renderer

``--simulate`` prints a short summary (``--json``: the whole result as JSON) and writes the logs
under ``runs/bridge-<mission>-<time>/`` (``--log-dir DIR``), never beside the mission file.
``--mission`` waits for a MOOSDB that is not up yet (retrying with backoff, saying so); Ctrl-C stops
it cleanly at any time.

Exit status: 0 done (or valid), 2 a bad mission file or argument, 3 the MOOSDB refused the name,
1 anything else. ``python -m bridge`` is the same program.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from channel_env.cli import ArgumentParser  # argparse's, with "did you mean" on a mistyped flag


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="channel-bridge", description="Drive MOOS-IvP vehicles (Heron USVs) with "
                                "the channel-env onboard autonomy and policies.")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--mission", metavar="TOML", help="run the bridge of --vehicle with this mission file")
    g.add_argument("--check", metavar="TOML", help="validate a mission file without connecting")
    g.add_argument("--simulate", metavar="TOML", help="run the whole fleet closed loop against simulated "
                   "Herons and stand-in MOOSDBs on this machine")
    g.add_argument("--replay", metavar="TOML", help="replay the LOG files of this mission into the renderer")
    p.add_argument("--vehicle", help="this vehicle's name (one of fleet.names)")
    p.add_argument("--no-resume", action="store_true", help="start afresh even when the vehicle's log exists")
    p.add_argument("--warp", type=float, help="--simulate: MOOSTimeWarp (default: the mission's moos.time_warp)")
    p.add_argument("--budget", type=float, default=600.0, help="--simulate: wall-clock budget in seconds (600)")
    p.add_argument("--seed", type=int, help="--simulate: override mission.seed")
    p.add_argument("--lockstep", action="store_true", help="--simulate: one thread on a stepped clock: the "
                   "run repeats exactly on any machine and takes no longer than the machine needs")
    p.add_argument("--moosdb", metavar="PATH", help="--simulate: run a real MOOSDB binary per vehicle "
                   "(loopback) instead of the built-in stand-in")
    p.add_argument("--restart", action="append", default=[], metavar="NAME=T",
                   help="--simulate --lockstep: kill NAME's bridge mid-leg from mission time T s on and resume "
                        "it from its log (repeatable)")
    p.add_argument("--json", action="store_true", help="--simulate: print the whole result as JSON")
    p.add_argument("--log-dir", metavar="DIR", help="--simulate: the mission logs' folder (default "
                   "runs/bridge-<mission>-<time>/)")
    p.add_argument("logs", nargs="*", help="--replay: log files (one per vehicle, fleet order)")
    p.add_argument("--truth", help="--replay: truth bathymetry (scenario or file) for the depth panel")
    p.add_argument("--out", default="replay.png", help="--replay: image of the last frame (.png) or an "
                   "animation (.gif, needs pillow)")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def _check(path) -> int:
    from bridge.mission_file import load_mission
    from bridge.node_messages import spec_overhead
    from bridge.policy_loader import check_spec

    m = load_mission(path)
    check_spec(m.cfg["policy"]["name"])
    g = m.geometry
    print(f"mission {m.cfg['mission']['name']!r}: OK")
    print(f"  datum {m.grid.lat0:.6f}, {m.grid.lon0:.6f}; grid {g.shape[0]} x {g.shape[1]} cells of "
          f"{g.cell_size_m:g} m, {int(g.navigable.sum())} navigable, rotation {g.rotation_deg:g} deg, "
          f"threshold {g.threshold_ft:g} ft")
    print(f"  policy {m.cfg['policy']['name']}, estimator {m.cfg['onboard']['estimator']}, "
          f"speed {m.cfg['motion']['speed_mps']:g} m/s, lead {m.cfg['motion']['lead_distance_m']:g} m")
    from channel_env.kinematics import MoveTable, default_start_poses

    moves = MoveTable(g.navigable)
    for n in m.names:
        vc = m.vehicle(n)
        st = vc["start"] or default_start_poses(m.bathymetry.start_cells, moves, len(m.names))[m.index(n)]
        chunk = m.cfg["comms"]["max_msg_length"] - spec_overhead(n, m.cfg["vars"]["node_message_in"])
        print(f"  {n}: MOOSDB {vc['host']}:{vc['port']}, start cell {st[:2]} heading {st[2]}, "
              f"radio chunks of {chunk} characters")
    return 0


def _simulate(a) -> int:
    from bridge.fleet import run_fleet
    from bridge.mission_file import load_mission

    restarts = {}
    for spec in a.restart:
        name, sep, t = spec.partition("=")
        try:
            restarts[name] = float(t)
        except ValueError:
            sep = ""
        if not sep:
            print(f"channel-bridge: --restart wants NAME=SECONDS, got {spec!r}", file=sys.stderr)
            return 2
    if restarts and not a.lockstep:
        print("channel-bridge: --restart needs --lockstep", file=sys.stderr)
        return 2
    m = load_mission(a.simulate)
    if unknown := sorted(set(restarts) - set(m.names)):
        print(f"channel-bridge: --restart names {unknown}, not in fleet.names {list(m.names)}", file=sys.stderr)
        return 2
    log_dir = a.log_dir or Path("runs") / f"bridge-{m.cfg['mission']['name']}-{time.strftime('%Y%m%d-%H%M%S')}"
    r = run_fleet(m, time_warp=a.warp, wall_budget_s=a.budget, seed=a.seed, moosdb=a.moosdb, lockstep=a.lockstep,
                  log_dir=Path(log_dir).resolve(), restarts=restarts)
    if a.json:
        print(json.dumps(r.as_row(), indent=1, default=str))
    else:
        print(summary(m, r, log_dir))
    return 1 if r.errors else 0


def summary(m, r, log_dir) -> str:
    """A few lines a person reads: the outcome, the traffic, each vehicle's end, the logs."""
    how = f"warp {r.time_warp:g}" + (", lockstep" if r.lockstep else "")
    head = f"{len(m.names)} vehicle(s) ({', '.join(m.names)}), {m.cfg['policy']['name']}, {how}: "
    if r.found:
        cells = ":".join(f"{a},{b}" for a, b in r.channel)
        head += (f"channel found by {r.found_by} at {r.mission_time_s:.1f} s mission time, "
                 f"{'valid' if r.valid else 'NOT valid'} against the truth\n  {len(r.channel)} cells: "
                 f"{cells if len(cells) <= 100 else cells[:100] + '...'}")
    else:
        head += f"no channel found by {r.mission_time_s:.1f} s mission time"
    lines = [head,
             f"  {r.decisions} decisions, {r.distance_m:,.0f} m run, {r.messages} messages ({r.chunks} chunks, "
             f"{r.bytes:,} B), {r.wall_s:.1f} s wall, bridge step {r.step_ms:.1f} ms",
             "  " + "; ".join(f"{n}: {why}" for n, why in r.reasons.items()),
             *(f"  {x['vehicle']}: restarted at {x['before']['t']:.1f} s, resumed with {x['after']['soundings']} "
               f"soundings and {x['after']['decisions']} decisions" for x in r.restarts),
             f"  logs: {log_dir}"]
    if r.errors:
        lines.append("  ERRORS: " + "; ".join(r.errors))
    return "\n".join(lines)


def _replay(a) -> int:
    from bridge.mission_file import load_mission
    from bridge.safety import replay

    m = load_mission(a.replay)
    if len(a.logs) != len(m.names):
        raise SystemExit(f"--replay needs one log per vehicle ({list(m.names)}), got {len(a.logs)}")
    truth = None
    if a.truth:
        from bridge.fleet import truth_of

        m.cfg["sim"]["truth"] = a.truth
        truth = truth_of(m)
    frames = list(replay(dict(zip(m.names, a.logs)), m.bathymetry, m.geometry.threshold_ft, truth=truth))
    if a.out.endswith(".gif"):
        try:
            from PIL import Image
        except ImportError:
            raise SystemExit("a .gif needs pillow: pip install 'channel-env[gif]'") from None
        ims = [Image.fromarray(f) for _, f in frames]
        ims[0].save(a.out, save_all=True, append_images=ims[1:], duration=250, loop=0)
    else:
        import matplotlib.image

        matplotlib.image.imsave(a.out, frames[-1][1])
    print(f"{len(frames)} frame(s), mission time {frames[-1][0]:.1f} s -> {a.out}")
    return 0


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if a.verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    from bridge.client import MOOSNameTaken
    from bridge.mission_file import MissionError
    from bridge.policy_loader import PolicyError

    try:
        if a.check:
            return _check(a.check)
        if a.simulate:
            return _simulate(a)
        if a.replay:
            return _replay(a)
        if not a.vehicle:
            print("channel-bridge: --mission needs --vehicle NAME", file=sys.stderr)
            return 2
        from bridge.backseat import Backseat
        from bridge.mission_file import load_mission

        m = load_mission(a.mission)
        b = Backseat(m, a.vehicle, resume=not a.no_resume)
        try:
            reason = b.run()
        except KeyboardInterrupt:
            reason = "interrupted (Ctrl-C)" if b.log is not None else "interrupted (Ctrl-C) before the MOOSDB answered"
        finally:
            b.close()
        print(f"{a.vehicle}: {reason}; log {b.log_path if b.log is not None else '(none written)'}")
        return 0
    except (MissionError, PolicyError) as e:
        print(f"channel-bridge: {e}", file=sys.stderr)
        return 2
    except MOOSNameTaken as e:
        print(f"channel-bridge: {e}", file=sys.stderr)
        return 3
