"""Where a channel-pursuit mission's time goes: the gap to the lower bound, decomposed.

For each mission (the benchmark's seeds, ``baselines.protocol.run_seed(0, scenario, vehicles, run)``,
env defaults) it records when each cell was first visited by any vehicle, then splits the mission time
``T`` into

* ``sweep``: until the first vehicle leaves its split sweep (a deep cell confirmed, or its part done);
* ``search``: from then until the last cell of the declared channel was first visited (``T_visit``):
  travel to candidates and the refuted candidates;
* ``consensus``: ``T - T_visit``, the wait for the map epoch that holds the last soundings
  (MDKC rounds every 40 s, published after ``n - 1`` 3 s iterations).

Bounds printed beside them: ``lower_bound_s`` (shortest true channel / (vehicles x speed), the
benchmark's) and ``reach_s`` = shortest true channel / speed: every vehicle starts on the start edge,
so some vehicle must itself cross the whole map to measure the goal end, whatever the team size.

Usage (repository root)::

    python docs/method_gap.py                          # paper-1..10, 1-4 vehicles, 1 run each
    python docs/method_gap.py --vehicles 3 --runs 2 --scenarios paper-6
"""

from __future__ import annotations

import argparse

import numpy as np

import channel_env
from agents import POLICIES, make_team
from baselines.execute import lower_bound_s
from baselines.protocol import PAPER_SCENARIOS, run_seed


def one(scenario: str, n: int, run: int, policy: str = "pursuit") -> dict:
    seed = run_seed(0, scenario, n, run)
    env = channel_env.parallel_env(scenario=scenario, n_vehicles=n, illegal_action="raise")
    u = env.unwrapped
    obs, infos = env.reset(seed=seed)
    team = make_team(env, POLICIES[policy], np.random.SeedSequence([seed, 0x5EED]))
    s = u.episode_summary()
    first: dict = {}
    for r, c, _ in s.poses:
        first.setdefault((r, c), 0.0)
    sweep_end = None if any(getattr(p, "mode", "") == "sweep" for p in team.policies.values()) else 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        s = u.episode_summary()
        for r, c, _ in s.poses:
            first.setdefault((r, c), s.mission_time_s)
        if sweep_end is None and any(getattr(p, "mode", "") != "sweep" for p in team.policies.values()):
            sweep_end = s.mission_time_s
    lb = lower_bound_s(u.bathymetry, n, float(u.config["speed_mps"]))
    t_visit = max((first.get(tuple(c), np.nan) for c in s.channel), default=np.nan)
    t = s.mission_time_s
    return {"T": t, "sweep": t if sweep_end is None else sweep_end, "T_visit": t_visit, "lb": lb, "reach": lb * n,
            "valid": s.valid}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=list(PAPER_SCENARIOS))
    ap.add_argument("--vehicles", nargs="+", type=int, default=[1, 2, 3, 4])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--policy", default="pursuit")
    args = ap.parse_args(argv)
    print(f"policy {args.policy}; scenarios {' '.join(args.scenarios)}; runs {args.runs}; env defaults")
    print("| vehicles | missions | mean T (s) | sweep (s) | search (s) | consensus (s) | T / lower bound | "
          "T / reach | reach (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in args.vehicles:
        rows = [one(s, n, k, args.policy) for s in args.scenarios for k in range(args.runs)]
        T = np.array([r["T"] for r in rows])
        sw = np.array([r["sweep"] for r in rows])
        tv = np.array([r["T_visit"] for r in rows])
        lb = np.array([r["lb"] for r in rows])
        reach = np.array([r["reach"] for r in rows])
        print(f"| {n} | {len(rows)} | {T.mean():.0f} | {sw.mean():.0f} | {np.nanmean(tv - sw):.0f} | "
              f"{np.nanmean(T - tv):.0f} | {np.mean(T / lb):.2f} | {np.mean(T / reach):.2f} | {reach.mean():.0f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
