"""Choosing between trained models: each one's missions on held-out random maps, one row per model.

Usage: ``python benchmarks/rl_selection.py MODEL.zip [MODEL.zip ...] [--vehicles 3] [--seed 0]
[--maps random:151 ...] [--temperature 0]``. Each model (MaskablePPO or PPO, told apart by its recorded
algorithm) runs one deterministic mission per map under its recorded env config (estimator, observation
layout, window, summary, ...), as :func:`baselines.rl.training.evaluate` runs the training's held-out
evaluation (``--temperature`` > 0: moves sampled with each vehicle's seeded Generator instead). It
prints, per model: channels found (valid), timeouts, the mean mission time with timeouts counted at
their limit, the time of every mission, and the wall time.

The default maps, ``random:151, 154, 157, 158, 160, 163, 165, 168, 169, 176``, are random maps with
20 m cells or more and a channel, never drawn in training (the training's random maps are drawn from
its seed; its held-out maps are ``random:100, 105, 109, 141``). They chose the shipped model
(``docs/rl.md``); no paper map is used to choose, so the paper protocol stays a test.
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

SELECTION_MAPS = [f"random:{k}" for k in (151, 154, 157, 158, 160, 163, 165, 168, 169, 176)]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="+", help="model files written by channel-train")
    ap.add_argument("--vehicles", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maps", nargs="+", default=SELECTION_MAPS)
    ap.add_argument("--temperature", type=float, default=0.0,
                    help="0: the most probable legal move; > 0: sampled from softmax(logits / T)")
    args = ap.parse_args(argv)

    import numpy as np

    from agents.learned import load_model
    from agents.learned_file import read_meta
    from baselines.rl.training import evaluate
    from channel_env.config import ENV_KEYS

    for path in args.models:
        meta = read_meta(path)
        cfg = meta["env_config"]
        opts = {k: v for k, v in cfg.items() if k in ENV_KEYS}   # the recorded config (no per-run keys)
        t0 = time.perf_counter()
        rows = evaluate(load_model(meta["algorithm"], path), args.maps, args.vehicles, opts, seeds=(args.seed,),
                        temperature=args.temperature)
        times = [r["mission_time_s"] for r in rows]
        found = sum(bool(r["found"] and r["valid"]) for r in rows)
        timeouts = sum(bool(r["timed_out"]) for r in rows)
        print(f"{path} ({args.vehicles} vehicles, temperature {args.temperature:g}): "
              f"found {found}/{len(rows)}, timeouts {timeouts}, "
              f"mean {np.mean(times):.0f} s (timeouts at their limit); "
              f"{', '.join(f'{t:.0f}' for t in times)} s; {time.perf_counter() - t0:.0f} s wall", flush=True)


if __name__ == "__main__":
    main()
