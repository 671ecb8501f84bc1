"""Training throughput of ``channel-train``: agent-steps/s of MaskablePPO, and where the time goes.

Usage: ``python benchmarks/bench_rl_throughput.py [--variants default grids v0 batch1024] [--envs 16]
[--env-workers 1 2] [--torch-threads 1] [--vehicles 3] [--timesteps 8064] [--maps random] [--min-cell-m M]
[--estimator cell_kalman] [--csv FILE]``.

Each run builds the training env and model exactly as ``channel-train`` does
(:func:`baselines.rl.training.make_venv`, :func:`~baselines.rl.training.build_model`: the vector core's
adapter for ``cell_kalman`` and one map entry, ``--envs`` missions stepped together over each
``--env-workers`` count of worker processes; with ``--min-cell-m`` the per-mission ``ParallelVecEnv``),
trains ``--timesteps`` agent-steps (``n_steps`` = ``2048 // (vehicles * envs)``, so a run holds several
whole rollouts and PPO updates) and prints agent-steps per wall second and per CPU second (this process's
CPU time plus its env workers'), with the shares of the wall time spent in the env (``step_async``,
``step_wait`` and ``reset`` of the VecEnv: this process stepping or waiting for its workers), in PPO's
updates (``model.train``) and in the rest (the policy's forward passes during the rollouts, the masks,
the rollout buffer), and the share of all CPU seconds spent in the env (the workers' and this process's
env calls). ``/crit-s`` divides by the critical path's CPU seconds: this process's CPU seconds plus,
for each ``reset`` / ``step``, the slowest worker's (``env_critical_cpu_s``; this process waits while its
workers step, and they wait while it runs the policy): the wall time a machine with a free core per
worker would take, whatever the load (an estimate: it leaves out the wake-up latencies and the cores'
shared caches). An agent-step is one vehicle's transition (a 3-vehicle env step is 3). Every combination of
``--variants`` x ``--env-workers`` x ``--torch-threads`` runs, one after another in one process (the
first is the baseline of the ratios), so their ratios are measured under the same load; BLAS uses one
thread, torch ``--torch-threads``. The run's settings and the load (``os.getloadavg``) are printed.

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
            env_workers: int = 1, torch_threads: int = 1, seed: int = 0) -> dict:
    """One run: ``{variant, workers, threads, venv, agent_steps, wall_s, cpu_s, rate, rate_cpu, env, update,
    rest, env_cpu, policy_cpu, critical_s, rate_critical, load}``."""
    import torch

    from baselines.rl.training import _limit_blas_threads, build_model, make_venv

    torch.set_num_threads(torch_threads)
    _limit_blas_threads()
    env_extra, hp, grids = VARIANTS[variant]
    with tempfile.TemporaryDirectory() as out:
        cfg = {"algorithm": "maskable_ppo", "vehicles": vehicles, "maps": list(maps), "min_cell_m": min_cell_m,
               "envs": envs, "env_workers": env_workers, "env_options": {"estimator": estimator, **env_extra},
               "seed": seed, "out": out, "tensorboard": False, "network_grids": grids,
               "hyperparameters": {"n_steps": max(16, 2048 // (vehicles * envs)), **hp}}
        venv = make_venv(cfg)
        inner = venv.unwrapped
        spent = dict.fromkeys(("env", "env_cpu", "update", "update_cpu"), 0.0)
        for name in ("step_async", "step_wait", "reset"):
            _timed(inner, name, spent, "env")
        try:
            model = build_model(cfg, venv)
            _timed(model, "train", spent, "update")
            w0, k0 = inner.worker_cpu_s(), inner.env_critical_cpu_s
            t0, c0 = time.perf_counter(), time.process_time()
            model.learn(total_timesteps=timesteps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            workers_cpu = inner.worker_cpu_s() - w0
            critical = cpu + inner.env_critical_cpu_s - k0
        finally:
            venv.close()
    n = int(model.num_timesteps)
    total_cpu = cpu + workers_cpu
    env_cpu = spent["env_cpu"] + workers_cpu
    return {"variant": variant, "workers": len([c for c in inner.copies if hasattr(c, "proc")]) or 1,
            "threads": torch_threads, "venv": type(inner).__name__, "agent_steps": n, "wall_s": round(wall, 2),
            "cpu_s": round(total_cpu, 2), "rate": n / wall, "rate_cpu": n / total_cpu,
            "critical_s": round(critical, 2), "rate_critical": n / critical, "env": spent["env"] / wall,
            "update": spent["update"] / wall, "rest": 1 - (spent["env"] + spent["update"]) / wall,
            "env_cpu": env_cpu / total_cpu, "policy_cpu": 1 - env_cpu / total_cpu, "load": os.getloadavg()[0]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", nargs="+", default=["default", "grids", "v0"], choices=sorted(VARIANTS))
    p.add_argument("--envs", type=int, default=16, help="missions stepped together (vector core) / env copies")
    p.add_argument("--env-workers", type=int, nargs="+", default=[1, 2],
                   help="worker counts of the vector core (channel-train's --env-workers), each run in turn")
    p.add_argument("--torch-threads", type=int, nargs="+", default=[1],
                   help="torch thread counts of the training process (channel-train's --torch-threads), each run in turn")
    p.add_argument("--vehicles", type=int, default=3)
    p.add_argument("--timesteps", type=int, default=8064)
    p.add_argument("--maps", nargs="+", default=["random"])
    p.add_argument("--min-cell-m", type=float, default=None)
    p.add_argument("--estimator", default="cell_kalman")
    p.add_argument("--csv", default=None, help="also write the rows to this CSV file")
    a = p.parse_args(argv)
    print(f"MaskablePPO through channel-train's make_venv/build_model: {a.envs} missions x {a.vehicles} vehicles, "
          f"maps {a.maps} (min cell {a.min_cell_m}), estimator {a.estimator}, {a.timesteps} agent-steps per "
          f"run, env workers {a.env_workers}, torch threads {a.torch_threads}, {os.cpu_count()} CPUs; "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    print(f"{'variant':<10} {'workers':>7} {'threads':>7} {'VecEnv':<15} {'steps':>6} {'/wall-s':>8} {'/cpu-s':>8} "
          f"{'/crit-s':>8} {'env':>5} {'update':>7} {'rest':>5} {'env cpu':>8} {'policy cpu':>10} {'load':>5}", flush=True)
    rows = []
    for v in a.variants:
        for w in a.env_workers:
            for t in a.torch_threads:
                r = measure(v, envs=a.envs, vehicles=a.vehicles, timesteps=a.timesteps, maps=a.maps,
                            min_cell_m=a.min_cell_m, estimator=a.estimator, env_workers=w, torch_threads=t)
                rows.append(r)
                print(f"{v:<10} {r['workers']:>7} {t:>7} {r['venv']:<15} {r['agent_steps']:>6} {r['rate']:>8.0f} "
                      f"{r['rate_cpu']:>8.0f} {r['rate_critical']:>8.0f} {r['env']:>5.0%} {r['update']:>7.0%} {r['rest']:>5.0%} "
                      f"{r['env_cpu']:>8.0%} {r['policy_cpu']:>10.0%} {r['load']:>5.2f}", flush=True)
    base = rows[0]
    name = [f"{r['variant']}/w{r['workers']}/t{r['threads']}" for r in rows]
    print("per wall second, against the first run: " + ", ".join(f"{n} {r['rate'] / base['rate']:.2f}x"
                                                                  for n, r in zip(name, rows)))
    print("per CPU second, against the first run: " + ", ".join(f"{n} {r['rate_cpu'] / base['rate_cpu']:.2f}x"
                                                                 for n, r in zip(name, rows)))
    print("per critical-path second (the idle-machine estimate), against the first run: " + ", ".join(
        f"{n} {r['rate_critical'] / base['rate_critical']:.2f}x" for n, r in zip(name, rows)))
    print("goal (issue 21): >= 3,000 agent-steps/s end to end")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
