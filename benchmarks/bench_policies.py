"""Decision time of the scripted policies: median and p95 milliseconds per ``act`` call.

Usage: ``python benchmarks/bench_policies.py [--scenario paper-1] [--estimator cell_kalman]
[--policies lawnmower ucb mvi] [--vehicles 1 4] [--decisions 1500] [--seed 0]``. One process, one
core (BLAS threads pinned to 1). Each (policy, vehicle count) runs missions (restarting on their
end) until ``--decisions`` act calls were timed; ``tick`` is not timed. Wall-clock
(``perf_counter``) and CPU (``thread_time``) milliseconds are both printed: on a loaded machine the
wall p95 shows the scheduler, the CPU p95 the policy. The map is ``paper-1``
(25 x 38 cells) by default; a policy's first decisions (cache fills, first plan) are included.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import channel_env  # noqa: E402
from agents import policy_class  # noqa: E402
from agents.team import make_team  # noqa: E402


def measure(policy, scenario, n_vehicles, estimator, decisions, seed=0):
    env = channel_env.parallel_env(scenario=scenario, n_vehicles=n_vehicles, estimator=estimator)
    u = env.unwrapped
    u.configure(illegal_action="raise")
    cls = policy_class(policy)
    times = []
    episode = 0
    while len(times) < decisions:
        obs, infos = env.reset(seed=seed + episode)
        team = make_team(env, cls, np.random.SeedSequence([seed + episode, 0x5EED]))
        episode += 1
        while env.agents and len(times) < decisions:
            t = u.mission_time_s
            actions = {}
            for a, p in team.policies.items():
                if a in obs:
                    p.tick(obs[a], t)
            for a in obs:
                if infos[a]["needs_action"]:
                    t0, c0 = time.perf_counter(), time.thread_time()
                    actions[a] = int(team.policies[a].act(obs[a], t))
                    times.append((time.perf_counter() - t0, time.thread_time() - c0))
                else:
                    actions[a] = 1
            obs, _, _, _, infos = env.step(actions)
    ms = np.array(times) * 1e3
    return np.median(ms, axis=0), np.percentile(ms, 95, axis=0), len(ms), episode


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper-1")
    ap.add_argument("--estimator", default="cell_kalman")
    ap.add_argument("--policies", nargs="+", default=["lawnmower", "ucb", "mvi"])
    ap.add_argument("--vehicles", nargs="+", type=int, default=[1, 4])
    ap.add_argument("--decisions", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        shape = channel_env.make_scenario(args.scenario).shape
    except Exception:  # noqa: BLE001 - a scenario may be missing; say so and stop
        raise SystemExit(f"scenario {args.scenario!r} is not available") from None
    print(f"scenario {args.scenario} ({shape[1]} x {shape[0]} cells), estimator {args.estimator}")
    print(f"{'policy':<10} {'vehicles':>8} {'decisions':>9} {'median ms':>10} {'p95 ms':>8} "
          f"{'cpu median':>10} {'cpu p95':>8}")
    for pol in args.policies:
        for n in args.vehicles:
            med, p95, k, _ = measure(pol, args.scenario, n, args.estimator, args.decisions, args.seed)
            print(f"{pol:<10} {n:>8} {k:>9} {med[0]:>10.3f} {p95[0]:>8.3f} {med[1]:>10.3f} {p95[1]:>8.3f}")


if __name__ == "__main__":
    main()
