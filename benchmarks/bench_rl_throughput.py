"""Training throughput of ``channel-train``: agent-steps/s of MaskablePPO, and where the time goes.

Usage: ``python benchmarks/bench_rl_throughput.py [--variants default grids v0 batch1024] [--envs 16]
[--vehicles 3] [--timesteps 8064] [--maps random] [--min-cell-m M] [--estimator cell_kalman] [--csv FILE]``.

Each variant builds the training env and model exactly as ``channel-train`` does
(:func:`baselines.rl.training.make_venv`, :func:`~baselines.rl.training.build_model`: the vector core's
adapter for ``cell_kalman`` and one map entry, ``--envs`` missions stepped together; with ``--min-cell-m``
the per-mission ``ParallelVecEnv``), trains ``--timesteps`` agent-steps (``n_steps`` =
``2048 // (vehicles * envs)``, so a run holds several whole rollouts and PPO updates) and prints
agent-steps per wall second and per CPU second of this process, with the shares of the wall time spent
in the env (``step_wait`` and ``reset`` of the VecEnv), in PPO's updates (``model.train``) and in the rest
(the policy's forward passes during the rollouts, the masks, the rollout buffer). An agent-step is one
vehicle's transition (a 3-vehicle env step is 3). The variants run one after another in one process,
so their ratios are measured under the same load; torch and BLAS use one thread each.

| variant | network and PPO settings |
|---|---|
| ``default`` | ``channel-train``'s defaults: the v1 per-action network (:mod:`agents.learned_action_net`), ``n_epochs`` 5, ``batch_size`` 256 |
| ``grids`` | ``--network-grids``: the v1 network with the v0 convolutions over window and summary as well |
| ``v0`` | ``--env observation=v0``: the v0 observation and its CNN (:mod:`agents.learned_net`) |
| ``batch1024`` | the default network, ``batch_size`` 1024 (fewer, larger minibatches per epoch) |
| ``epochs2`` | the default network, ``n_epochs`` 2 |
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

VARIANTS = {"default": ({}, {}, False), "grids": ({}, {}, True), "v0": ({"observation": "v0"}, {}, False),
            "batch1024": ({}, {"batch_size": 1024}, False), "epochs2": ({}, {"n_epochs": 2}, False)}


def _timed(obj, name: str, spent: dict, key: str) -> None:
    """Wrap ``obj.name`` so its wall and CPU seconds add to ``spent[key]`` / ``spent[key + '_cpu']``."""
    f = getattr(obj, name)

    def wrapper(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return f(*a, **k)
        finally:
            spent[key] += time.perf_counter() - t
            spent[key + "_cpu"] += time.process_time() - c
    setattr(obj, name, wrapper)


def measure(variant: str, *, envs: int, vehicles: int, timesteps: int, maps, min_cell_m, estimator: str,
            seed: int = 0) -> dict:
    """One variant's run: ``{variant, venv, agent_steps, wall_s, cpu_s, rate, rate_cpu, env, update, rest}``."""
    import torch

    from baselines.rl.training import _limit_blas_threads, build_model, make_venv

    torch.set_num_threads(1)
    _limit_blas_threads()
    env_extra, hp, grids = VARIANTS[variant]
    with tempfile.TemporaryDirectory() as out:
        cfg = {"algorithm": "maskable_ppo", "vehicles": vehicles, "maps": list(maps), "min_cell_m": min_cell_m,
               "envs": envs, "env_options": {"estimator": estimator, **env_extra}, "seed": seed, "out": out,
               "tensorboard": False, "network_grids": grids,
               "hyperparameters": {"n_steps": max(16, 2048 // (vehicles * envs)), **hp}}
        venv = make_venv(cfg)
        inner = venv.unwrapped
        spent = dict.fromkeys(("env", "env_cpu", "update", "update_cpu"), 0.0)
        for name in ("step_wait", "reset"):
            _timed(inner, name, spent, "env")
        try:
            model = build_model(cfg, venv)
            _timed(model, "train", spent, "update")
            t0, c0 = time.perf_counter(), time.process_time()
            model.learn(total_timesteps=timesteps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            venv.close()
    n = int(model.num_timesteps)
    return {"variant": variant, "venv": type(inner).__name__, "agent_steps": n, "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2), "rate": n / wall, "rate_cpu": n / cpu, "env": spent["env"] / wall,
            "update": spent["update"] / wall, "rest": 1 - (spent["env"] + spent["update"]) / wall,
            "env_cpu": spent["env_cpu"] / cpu, "policy_cpu": 1 - spent["env_cpu"] / cpu,
            "load": os.getloadavg()[0]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", default=["default", "grids", "v0"], choices=sorted(VARIANTS))
    p.add_argument("--envs", type=int, default=16, help="missions stepped together (vector core) / env copies")
    p.add_argument("--vehicles", type=int, default=3)
    p.add_argument("--timesteps", type=int, default=8064)
    p.add_argument("--maps", nargs="+", default=["random"])
    p.add_argument("--min-cell-m", type=float, default=None)
    p.add_argument("--estimator", default="cell_kalman")
    p.add_argument("--csv", default=None, help="also write the rows to this CSV file")
    a = p.parse_args(argv)
    print(f"MaskablePPO through channel-train's make_venv/build_model: {a.envs} missions x {a.vehicles} vehicles, "
          f"maps {a.maps} (min cell {a.min_cell_m}), estimator {a.estimator}, {a.timesteps} agent-steps per "
          f"variant; load average {os.getloadavg()[0]:.2f}", flush=True)
    print(f"{'variant':<10} {'VecEnv':<15} {'steps':>6} {'/wall-s':>8} {'/cpu-s':>8} {'env':>5} {'update':>7} "
          f"{'rest':>5} {'policy cpu':>10} {'load':>5}", flush=True)
    rows = []
    for v in a.variants:
        r = measure(v, envs=a.envs, vehicles=a.vehicles, timesteps=a.timesteps, maps=a.maps,
                    min_cell_m=a.min_cell_m, estimator=a.estimator)
        rows.append(r)
        print(f"{v:<10} {r['venv']:<15} {r['agent_steps']:>6} {r['rate']:>8.0f} {r['rate_cpu']:>8.0f} "
              f"{r['env']:>5.0%} {r['update']:>7.0%} {r['rest']:>5.0%} {r['policy_cpu']:>10.0%} {r['load']:>5.2f}",
              flush=True)
    base = rows[0]["rate_cpu"]
    print("per CPU second, against the first variant: " + ", ".join(f"{r['variant']} {r['rate_cpu'] / base:.2f}x"
                                                                     for r in rows))
    print("goal (issue 21): >= 3,000 agent-steps/s end to end")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
