"""What a v1 model's moves follow: how often its move is the best move by each route feature of the v1 block.

Usage: ``python benchmarks/rl_what_learned.py [MODEL.zip]`` (default: the shipped model). It drives
``random:151``, ``random:163`` and ``random:168`` (selection maps) with 1 and 3 vehicles, seed 0, under the
model's recorded config, and at every decision with more than one legal move compares the model's move
with the move of least route after it (:mod:`channel_env.action_features`, features 6, 8 and 10: to the
nearest open candidate cell, to the vehicle's own share of them, to the nearest unmeasured cell; ties to
ahead), and counts how often its target cell is on the candidate channel and open on it.
"""

from __future__ import annotations

import os
import sys

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def main(argv=None) -> None:
    import numpy as np

    import channel_env
    from agents.learned import load_model, masked_action
    from agents.learned_file import read_meta
    from channel_env.config import ENV_KEYS
    from channel_env.observation import split_observation

    args = sys.argv[1:] if argv is None else argv
    path = args[0] if args else os.path.join(os.path.dirname(__file__), "..", "baselines", "models",
                                             "maskable_ppo_channel.zip")
    meta = read_meta(path)
    cfg = {k: v for k, v in meta["env_config"].items() if k in ENV_KEYS}
    if cfg.get("observation") != "v1":
        raise SystemExit(f"{path}: trained on observation={cfg.get('observation')!r}; this reads the v1 block")
    net = load_model(meta["algorithm"], path)
    rows = []
    for scen in ("random:151", "random:163", "random:168"):
        for n in (1, 3):
            env = channel_env.parallel_env(scenario=scen, n_vehicles=n, **cfg)
            obs, infos = env.reset(seed=0)
            while env.agents:
                acts = {}
                for a in env.agents:
                    acts[a] = masked_action(net, obs[a])
                    m = obs[a]["action_mask"].astype(bool)
                    if infos[a]["needs_action"] and m.sum() > 1:
                        rows.append((acts[a], m, split_observation(obs[a]["observation"], env.unwrapped.config)["actions"]))
                obs, _, _, _, infos = env.step(acts)
    print(f"{path}: {len(rows)} decisions with more than one legal move")
    for k, name in ((6, "nearest open candidate cell"), (8, "own share of the open cells"),
                    (10, "nearest unmeasured cell")):
        agree = np.mean([np.argmin(np.where(m, A[:, k], 99.0) + 1e-3 * (np.arange(A.shape[0]) != 1)) == a
                         for a, m, A in rows])
        print(f"the model's move is the best move toward the {name}: {agree:.2f}")
    print(f"its target cell is on the candidate in {np.mean([A[a, 3] for a, _, A in rows]):.2f} and an open "
          f"candidate cell in {np.mean([A[a, 4] for a, _, A in rows]):.2f} of them")


if __name__ == "__main__":
    main()
