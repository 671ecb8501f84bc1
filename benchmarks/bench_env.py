"""Environment throughput: env-steps/s and decisions/s with random legal actions.

Usage: ``python benchmarks/bench_env.py [--scenario paper-1] [--estimator cell_kalman]
[--vehicles 1 2 4 8] [--seconds 5]``. One process, one core (BLAS threads pinned to 1). A
"decision" is one vehicle choosing its next move (a step may hold several, or none when a policy's
wake-up ends it). Episodes run to their end (found channel or the 8000 s limit) and restart.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import channel_env  # noqa: E402


def measure(scenario, n_vehicles, estimator, seconds, seed=0):
    env = channel_env.parallel_env(scenario=scenario, n_vehicles=n_vehicles, estimator=estimator)
    rng = np.random.default_rng(seed)
    steps = decisions = episodes = 0
    t_end = time.perf_counter() + seconds
    t0 = time.perf_counter()
    while time.perf_counter() < t_end:
        obs, infos = env.reset(seed=int(rng.integers(1 << 30)))
        episodes += 1
        while env.agents:
            actions = {}
            for a in env.agents:
                m = obs[a]["action_mask"]
                legal = np.flatnonzero(m)
                actions[a] = int(legal[rng.integers(len(legal))])
                decisions += bool(infos[a]["needs_action"])
            obs, _, _, _, infos = env.step(actions)
            steps += 1
    wall = time.perf_counter() - t0
    return steps / wall, decisions / wall, episodes, wall


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--estimator", default="cell_kalman")
    p.add_argument("--vehicles", type=int, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--seconds", type=float, default=5.0)
    a = p.parse_args(argv)
    print(f"scenario={a.scenario} estimator={a.estimator} (random legal actions, one core)")
    print(f"{'vehicles':>8} {'env-steps/s':>12} {'decisions/s':>12} {'episodes':>9}")
    for n in a.vehicles:
        sps, dps, eps, _ = measure(a.scenario, n, a.estimator, a.seconds)
        print(f"{n:>8} {sps:>12.0f} {dps:>12.0f} {eps:>9}")


if __name__ == "__main__":
    main()
