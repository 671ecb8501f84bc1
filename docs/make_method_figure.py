"""Draw one channel-pursuit mission into ``docs/method_mission.png`` (the figure of ``docs/method.md``).

The env's own renderer (:mod:`channel_env.rendering`) at the mission's end: truth, vehicle 0's belief
mean and variance, every vehicle's track and the declared channel. Default settings: ``paper-9`` (a
channel that ends at row 29 beside the true one), 4 vehicles (pursuit's two hypotheses), the env
defaults (``exact_gp``), the benchmark's seed of run 0 (``baselines.protocol.run_seed(0, scenario,
vehicles, 0)``); pursuit's defaults, or ``KEY=VALUE`` options after the team size. Run from the
repository root::

    python docs/make_method_figure.py                      # paper-9, 4 vehicles
    python docs/make_method_figure.py paper-6 3            # another map / team size
    python docs/make_method_figure.py paper-9 4 hypotheses=1   # v3 on the same mission
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import channel_env  # noqa: E402
from agents import POLICIES, make_team  # noqa: E402
from baselines.protocol import parse_value, run_seed  # noqa: E402

OUT = Path(__file__).resolve().parent / "method_mission.png"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    scenario = argv[0] if argv else "paper-9"
    n = int(argv[1]) if len(argv) > 1 else 4
    options = {k: parse_value(v) for k, v in (a.split("=", 1) for a in argv[2:])}
    seed = run_seed(0, scenario, n, 0)
    env = channel_env.parallel_env(scenario=scenario, n_vehicles=n, render_mode="rgb_array",
                                   illegal_action="raise")
    u = env.unwrapped
    obs, infos = env.reset(seed=seed)
    team = make_team(env, POLICIES["pursuit"], np.random.SeedSequence([seed, 0x5EED]), **options)
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
    frame = env.render()
    s = u.episode_summary()
    plt.imsave(OUT, frame)
    print(f"{scenario}, {n} vehicles, seed {seed}: {s.mission_time_s:.0f} s, channel {'valid' if s.valid else 'NOT valid'}"
          f" -> {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
