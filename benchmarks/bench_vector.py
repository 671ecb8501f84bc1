"""Throughput of the vector core against B, beside MPE and VMAS; and end-to-end MaskablePPO training.

Usage: ``python benchmarks/bench_vector.py [--B 1 16 256 4096] [--seconds 3 | --steps N] [--no-mpe] [--no-vmas]
[--train] [--train-envs 16] [--train-timesteps 6144] [--csv FILE] [--plot PNG]``;
``--plot PNG --from-csv FILE`` redraws the figure from a CSV without measuring.

For each B it prints agent-decisions/s of :class:`channel_env.vector.VectorChannelEnv` (``paper-1``,
N = 3 vehicles, ``cell_kalman``, random legal actions from the masks, observations built; a decision is
one vehicle choosing a move: ``infos["needs_action"]`` summed over the steps), and in the same run, at
the same B, agent-steps/s of mpe2's ``simple_spread_v4`` (parallel API, 3 agents; B envs stepped one
after another, random actions) and of VMAS ``simple_spread`` on CPU (3 agents, ``num_envs = B``,
random discrete actions); every agent of MPE and VMAS acts on every step. Each (simulator, B) runs in
its own fresh process pinned to one core (``os.sched_setaffinity``, torch and BLAS one thread), for
``--seconds`` of stepping after one warm-up step (at least two steps), or exactly ``--steps`` steps (a
before/after comparison of code of different speeds: a time window would cover different parts of the
missions, whose steps cost differently as beliefs fill in), and reports its peak resident memory
(``ru_maxrss``); rates per wall second and per CPU second of that process (on a shared machine
the second is the steadier). The ratios ours / MPE and ours / VMAS (wall) are printed per B. ``pip install
mpe2 vmas`` (the ``bench`` extra) for the comparisons.

``--train``: MaskablePPO through ``channel-train``'s own builders (:func:`baselines.rl.training.make_venv`,
:func:`~baselines.rl.training.build_model`, so on the vector core's adapter), ``--train-envs`` missions
of 3 vehicles on random maps, ``cell_kalman``; prints agent-steps/s and the shares of wall time in the
env (``step_wait`` and ``reset``), in PPO's updates (``model.train``) and in the rest (the policy's forward
passes during the rollouts, the rollout buffer).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _peak_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


_STEPS = [0]  # --steps: a fixed number of timed steps instead of --seconds (set in the child)


def _timed(step, seconds: float) -> dict:
    """Run ``step()`` (returns agent-decisions) once to warm up, then for ``seconds`` (at least 2 calls),
    or exactly ``--steps`` calls: the rate per wall second and per CPU second of this process (the machine
    may be shared)."""
    step()
    n, k, t0, c0 = 0, 0, time.perf_counter(), time.process_time()
    while (k < _STEPS[0]) if _STEPS[0] else (k < 2 or time.perf_counter() - t0 < seconds):
        n += step()
        k += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"rate": n / wall, "rate_cpu": n / cpu, "steps": k, "wall_s": wall, "cpu_s": cpu}


def run_ours(B: int, seconds: float) -> dict:
    import numpy as np

    from channel_env.vector import VectorChannelEnv

    t0 = time.perf_counter()
    venv = VectorChannelEnv(B, scenario="paper-1", n_vehicles=3, estimator="cell_kalman", copy=False)
    state = {"obs": venv.reset(seed=0)[0], "need": None}
    build_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    state["need"] = np.ones((B, 3), dtype=bool)

    def step():
        d = int(state["need"].sum())
        obs, *_, infos = venv.step(venv.sample_actions(state["obs"]["action_mask"], rng))
        state["obs"], state["need"] = obs, infos["needs_action"]
        return d

    return {**_timed(step, seconds), "build_s": build_s}


def run_mpe(B: int, seconds: float) -> dict:
    from mpe2 import simple_spread_v4

    envs = [simple_spread_v4.parallel_env(N=3, max_cycles=25) for _ in range(B)]
    for j, e in enumerate(envs):
        e.reset(seed=j)
    spaces = [{a: e.action_space(a) for a in e.possible_agents} for e in envs]
    for j, sp in enumerate(spaces):
        for i, s in enumerate(sp.values()):
            s.seed(j * 3 + i)

    def step():
        n = 0
        for e, sp in zip(envs, spaces):
            if not e.agents:
                e.reset()
            acts = {a: sp[a].sample() for a in e.agents}
            e.step(acts)
            n += len(acts)
        return n

    return _timed(step, seconds)


def run_vmas(B: int, seconds: float) -> dict:
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env("simple_spread", num_envs=B, device="cpu", continuous_actions=False, seed=0, n_agents=3)
    env.reset()
    g = torch.Generator().manual_seed(0)

    def step():
        acts = [torch.randint(0, 5, (B,), generator=g) for _ in env.agents]
        _, _, dones, _ = env.step(acts)
        if dones.any():
            for j in torch.nonzero(dones).flatten().tolist():
                env.reset_at(j)
        return B * len(env.agents)

    return _timed(step, seconds)


RUNNERS = {"ours": run_ours, "mpe": run_mpe, "vmas": run_vmas}


def _child(which: str, B: int, seconds: float, steps: int = 0) -> None:
    _STEPS[0] = int(steps)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    out = RUNNERS[which](B, seconds)
    out["peak_mib"] = _peak_mib()
    print("RESULT " + json.dumps(out), flush=True)


def measure(which: str, B: int, seconds: float, steps: int = 0) -> dict:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", which, str(B), str(seconds),
                        str(steps)],
                       capture_output=True, text=True, env=env, cwd=ROOT)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (p.stderr.strip().splitlines() or ["failed"])[-1]}


def train_throughput(envs: int, timesteps: int) -> None:
    import tempfile

    import torch

    from baselines.rl.training import build_model, make_venv

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as out:
        cfg = {"algorithm": "maskable_ppo", "vehicles": 3, "maps": ["random"], "min_cell_m": None, "envs": envs,
               "env_options": {"estimator": "cell_kalman"}, "seed": 0, "out": out, "tensorboard": False,
               "hyperparameters": {"n_steps": max(16, 2048 // (3 * envs))}}
        venv = make_venv(cfg)
        inner = venv.unwrapped
        spent = {"env": 0.0, "env_cpu": 0.0}
        for name in ("step_wait", "reset"):
            f = getattr(inner, name)

            def timed(*a, _f=f, **k):
                t, c = time.perf_counter(), time.process_time()
                try:
                    return _f(*a, **k)
                finally:
                    spent["env"] += time.perf_counter() - t
                    spent["env_cpu"] += time.process_time() - c
            setattr(inner, name, timed)
        try:
            model = build_model(cfg, venv)
            upd = model.train

            def timed_train(_f=upd):
                t = time.perf_counter()
                try:
                    return _f()
                finally:
                    spent["update"] += time.perf_counter() - t
            model.train = timed_train
            spent["env"] = spent["env_cpu"] = spent["update"] = 0.0
            t0, c0 = time.perf_counter(), time.process_time()
            model.learn(total_timesteps=timesteps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            venv.close()
    rate = model.num_timesteps / wall
    print(f"MaskablePPO via channel-train's make_venv/build_model ({type(inner).__name__}, {envs} missions x 3 "
          f"vehicles, random maps, cell_kalman, n_steps {cfg['hyperparameters']['n_steps']}): "
          f"{model.num_timesteps} agent-steps in {wall:.1f} s = {rate:.0f} agent-steps/s; env {spent['env'] / wall:.0%}, "
          f"PPO updates {spent['update'] / wall:.0%}, the rest (policy forward passes in the rollouts, buffers) "
          f"{1 - (spent['env'] + spent['update']) / wall:.0%} (goal >= 3000 agent-steps/s); per CPU second "
          f"{model.num_timesteps / cpu:.0f} agent-steps/s, env {spent['env_cpu'] / cpu:.0%} of the CPU time", flush=True)


def plot(rows: list[dict], path: str) -> None:
    """Log-log throughput against B: ours, MPE and VMAS (what the CSV of a run holds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    labels = {"ours": "channel_env.vector (agent-decisions/s)", "mpe": "mpe2 simple_spread_v4 (agent-steps/s)",
              "vmas": "VMAS simple_spread, CPU (agent-steps/s)"}
    key = "rate_cpu" if any(r.get("ours_rate_cpu") not in (None, "") for r in rows) else "rate"
    for w, label in labels.items():
        pts = [(int(r["B"]), float(r[f"{w}_{key}"])) for r in rows if r.get(f"{w}_{key}") not in (None, "")]
        if pts:
            ax.plot(*zip(*pts), marker="o", label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("B (missions / envs stepped together)")
    ax.set_ylabel("per CPU second, one core" if key == "rate_cpu" else "per second, one core")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--B", type=int, nargs="+", default=[1, 16, 256, 4096])
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--steps", type=int, default=0,
                   help="time exactly this many steps after the warm-up instead of --seconds (the same part of "
                        "the missions for code of any speed: a before/after comparison)")
    p.add_argument("--no-mpe", action="store_true")
    p.add_argument("--no-vmas", action="store_true")
    p.add_argument("--train", action="store_true")
    p.add_argument("--train-envs", type=int, default=16)
    p.add_argument("--train-timesteps", type=int, default=6144)
    p.add_argument("--csv", default=None, help="also write the table to this CSV file")
    p.add_argument("--plot", default=None, metavar="PNG", help="draw the log-log figure")
    p.add_argument("--from-csv", default=None, metavar="FILE", help="with --plot: redraw from this CSV, no runs")
    p.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.from_csv:
        import csv

        with open(a.from_csv) as f:
            plot(list(csv.DictReader(f)), a.plot or "vector_throughput.png")
        return
    if a.child:
        _child(a.child[0], int(a.child[1]), float(a.child[2]), int(a.child[3]))
        return
    which = ["ours"] + ([] if a.no_mpe else ["mpe"]) + ([] if a.no_vmas else ["vmas"])
    span = f"{a.steps} steps" if a.steps else f"{a.seconds:g} s"
    print(f"one core per measurement, {span} each after a warm-up step; load average {os.getloadavg()[0]:.2f}; "
          "ours: paper-1, 3 vehicles, cell_kalman, agent-decisions/s; MPE simple_spread_v4 and VMAS "
          "simple_spread (CPU): agent-steps/s", flush=True)
    head = f"{'B':>5} " + " ".join(f"{w + ' /s':>11} {w + ' /cpu-s':>11} {w + ' MiB':>9}" for w in which)
    head += "".join(f" {'ours/' + w:>10}" for w in which[1:])
    print(head, flush=True)
    rows = []
    for B in a.B:
        res = {w: measure(w, B, a.seconds, a.steps) for w in which}
        line = f"{B:>5} "
        for w in which:
            r = res[w]
            line += (f"{r['rate']:>11.0f} {r['rate_cpu']:>11.0f} {r['peak_mib']:>9.0f} " if "rate" in r
                     else f"{'error':>11} {'':>11} {'':>9} ")
        for w in which[1:]:
            ok = "rate" in res[w] and "rate" in res["ours"]
            line += f" {res['ours']['rate'] / res[w]['rate']:>9.3f}x" if ok else f" {'-':>10}"
        print(line.rstrip(), flush=True)
        for w in which:
            if "error" in res[w]:
                print(f"  {w} at B={B}: {res[w]['error']}", flush=True)
        rows.append({"B": B, **{f"{w}_{k}": v for w in which for k, v in res[w].items()}})
    if a.csv:
        import csv

        keys = sorted({k for r in rows for k in r}, key=lambda k: (k != "B", k))
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    if a.plot:
        plot(rows, a.plot)
    if a.train:
        train_throughput(a.train_envs, a.train_timesteps)


if __name__ == "__main__":
    main()
