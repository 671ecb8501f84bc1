"""Training throughput of ``channel-train``: agent-steps/s of PPO / MaskablePPO with 1 and 2 env processes.

Usage: ``python benchmarks/bench_rl_throughput.py [--algo maskable_ppo] [--vehicles 3] [--envs 1 2]
[--timesteps 3072] [--maps random] [--min-cell-m 20]``. For each ``--envs`` value it builds the
training env and model exactly as ``channel-train`` does (:func:`baselines.rl.training.make_venv`,
:func:`~baselines.rl.training.build_model`; ``n_steps`` 256 here so a short run holds whole PPO
updates), trains ``--timesteps`` agent-steps and prints agent-steps/s (an agent-step is one vehicle's
transition: a 3-vehicle env step is 3). ``--envs 1`` steps its env copy in the training process;
``--envs 2`` runs two copies in two worker processes. torch and BLAS use one thread each. It also
prints the load average, since the figures depend on what else runs on the machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def measure(algo, vehicles, envs, timesteps, maps, min_cell_m, seed=0) -> float:
    import torch

    from baselines.rl.training import build_model, make_venv

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as out:
        cfg = {"algorithm": algo, "vehicles": vehicles, "maps": maps, "min_cell_m": min_cell_m, "envs": envs,
               "env_options": {}, "seed": seed, "out": out, "tensorboard": False,
               "hyperparameters": {"n_steps": 256}}
        venv = make_venv(cfg)
        try:
            model = build_model(cfg, venv)
            t0 = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            dt = time.perf_counter() - t0
            return model.num_timesteps / dt
        finally:
            venv.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="maskable_ppo", choices=("ppo", "maskable_ppo"))
    p.add_argument("--vehicles", type=int, default=3)
    p.add_argument("--envs", type=int, nargs="+", default=[1, 2])
    p.add_argument("--timesteps", type=int, default=3072)
    p.add_argument("--maps", nargs="+", default=["random"])
    p.add_argument("--min-cell-m", type=float, default=20.0)
    a = p.parse_args()
    print(f"{a.algo}, {a.vehicles} vehicles per copy, maps {a.maps} (min cell {a.min_cell_m} m), "
          f"{a.timesteps} agent-steps, estimator = the env default")
    for k in a.envs:
        rate = measure(a.algo, a.vehicles, k, a.timesteps, a.maps, a.min_cell_m)
        print(f"envs={k} ({'in-process' if k == 1 else f'{k} worker processes'}): {rate:.0f} agent-steps/s "
              f"(load average {os.getloadavg()[0]:.2f})", flush=True)


if __name__ == "__main__":
    main()
