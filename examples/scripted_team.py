"""Run one mission of a scripted team and print the paper's metrics.

    python examples/scripted_team.py --policy pbacs --scenario paper-1 --vehicles 3 --estimator cell_kalman

Every vehicle decides from its own observation, onboard belief and radio (see agents/base.py).
"""

from __future__ import annotations

import argparse

import agents
import channel_env


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="pbacs", choices=sorted(agents.POLICIES))
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--vehicles", type=int, default=3)
    p.add_argument("--estimator", default="cell_kalman", help="cell_kalman (fast), exact_gp or fast_gpr (the paper's)")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    env = channel_env.parallel_env(scenario=a.scenario, n_vehicles=a.vehicles, estimator=a.estimator)
    r = agents.run_episode(env, a.policy, seed=a.seed)
    print(f"{a.policy} x{a.vehicles} on {a.scenario} ({a.estimator}, seed {a.seed}):")
    print(f"  found={r.found} valid={r.valid} timed_out={r.timed_out} mission_time={r.mission_time_s:.1f} s")
    print(f"  time on channel {100 * r.time_on_channel_frac:.1f} %, distance {r.distance_m:.0f} m, "
          f"{r.messages} messages / {r.bytes} bytes, {r.decisions} decisions in {r.wall_s:.2f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
