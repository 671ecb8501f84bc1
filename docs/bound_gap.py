"""Where a mission's time goes beyond ``bound_s``: each vehicle's moves sorted by what they did.

For each mission (the benchmark's seeds, ``baselines.protocol.run_seed(0, scenario, vehicles, run)``,
env defaults unless ``--env``) every move of every vehicle (cell centre to cell centre) is put in one
class, by its arrival cell and the vehicle's mode when it left:

* ``sweep``: pursuit's split sweep of the start edge;
* ``channel``: the first sounding by anyone of a cell of the channel the mission declared (work no
  team can skip);
* ``explore``: the first sounding of any other cell (candidates later refuted, hedges, fallbacks);
* ``transit``: a cell already sounded (travel to a run, turn-arounds, going back).

Per team size it prints the mean mission time ``T``, ``bound_s``, ``oracle_s`` (:mod:`baselines.bounds`),
the wait after the declared channel's last cell was first sounded (``epoch wait``: map epochs, 40 s
rounds), refutations per vehicle (pursuit's ``refuted`` events) and the vehicle-seconds of each class
divided by the team size (each class is then a share of ``T``; a vehicle lost or idle counts nothing).

Usage (repository root)::

    python docs/bound_gap.py                                   # paper-1..10, 1-4 vehicles, run 0
    python docs/bound_gap.py --vehicles 3 --scenarios paper-2 paper-4 --option hedge_cost=5
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import channel_env
from agents import POLICIES, make_team
from baselines.bounds import mission_bounds
from baselines.protocol import PAPER_SCENARIOS, parse_value, run_seed

CLASSES = ("sweep", "channel", "explore", "transit")


def one(scenario: str, n: int, run: int, policy: str = "pursuit", env: dict | None = None,
        options: dict | None = None) -> dict:
    seed = run_seed(0, scenario, n, run)
    e = channel_env.parallel_env(scenario=scenario, n_vehicles=n, illegal_action="raise", **(env or {}))
    u = e.unwrapped
    obs, infos = e.reset(seed=seed)
    m = u.mission
    bounds = mission_bounds(m)
    team = make_team(e, POLICIES[policy], np.random.SeedSequence([seed, 0x5EED]), **(options or {}))
    pols = list(team.policies.values())
    first = {(int(m.r[i]), int(m.c[i])): 0.0 for i in range(n)}
    cell = [(int(m.r[i]), int(m.c[i])) for i in range(n)]
    t_arr = [0.0] * n
    mode = [getattr(p, "mode", "") for p in pols]
    moves = []  # (vehicle, seconds, arrival cell, mode at departure, first visit?)
    while e.agents:
        obs, _, _, _, infos = e.step(team.actions(obs, infos, u.mission_time_s))
        for i in range(n):
            now = (int(m.r[i]), int(m.c[i]))
            if now != cell[i]:
                moves.append((i, float(m.t) - t_arr[i], now, mode[i], now not in first))
                first.setdefault(now, float(m.t))
                cell[i], t_arr[i] = now, float(m.t)
            mode[i] = getattr(pols[i], "mode", "")
    e.close()
    chan = {tuple(c) for c in (m.channel or [])}
    secs = dict.fromkeys(CLASSES, 0.0)
    for _, dt, c, md, new in moves:
        k = "sweep" if md == "sweep" else ("channel" if new and c in chan else ("explore" if new else "transit"))
        secs[k] += dt / n
    t_visit = max((first.get(c, np.nan) for c in chan), default=np.nan)
    refuted = np.mean([sum(1 for ev in getattr(p, "events", ()) if ev[1] == "refuted") for p in pols])
    return {"T": float(m.t), "valid": bool(m.valid()), "bound": bounds["bound_s"], "oracle": bounds["oracle_s"],
            "wait": float(m.t) - t_visit, "refuted": float(refuted), **secs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=list(PAPER_SCENARIOS))
    ap.add_argument("--vehicles", nargs="+", type=int, default=[1, 2, 3, 4])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--policy", default="pursuit")
    ap.add_argument("--env", nargs="*", default=[], help="env options KEY=VALUE")
    ap.add_argument("--option", nargs="*", default=[], help="policy options KEY=VALUE")
    args = ap.parse_args(argv)
    env = {k: parse_value(v) for k, v in (s.split("=", 1) for s in args.env)}
    opts = {k: parse_value(v) for k, v in (s.split("=", 1) for s in args.option)}
    print(f"policy {args.policy} {json.dumps(opts)}; scenarios {' '.join(args.scenarios)}; runs {args.runs}; "
          f"env {json.dumps(env) if env else 'defaults'}")
    print("| vehicles | missions | T (s) | bound_s | oracle_s | T / bound | epoch wait (s) | refuted / vehicle | "
          + " | ".join(f"{c} (s)" for c in CLASSES) + " |")
    print("|---" * (8 + len(CLASSES)) + "|")
    for n in args.vehicles:
        rows = [one(s, n, k, args.policy, env, opts) for s in args.scenarios for k in range(args.runs)]
        a = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
        print(f"| {n} | {len(rows)} | {a['T'].mean():.0f} | {a['bound'].mean():.0f} | {a['oracle'].mean():.0f} | "
              f"{np.mean(a['T'] / a['bound']):.2f} | {np.nanmean(a['wait']):.0f} | {a['refuted'].mean():.1f} | "
              + " | ".join(f"{a[c].mean():.0f}" for c in CLASSES) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
