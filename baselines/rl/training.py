"""The training run behind ``channel-train`` (:func:`train`): PPO / MaskablePPO with parameter sharing.

Every vehicle of every mission is one sub-environment, wrapped in SB3's ``VecMonitor``. When the
config is one the vector core runs (:mod:`baselines.rl.training_venv`: one map entry, ``cell_kalman``, heading
moves) the ``envs`` missions are stepped together in this process by
:class:`~baselines.rl.vector_vec_env.VectorVecEnv`; otherwise by a
:class:`~baselines.rl.vec_env.ParallelVecEnv` (one copy runs in the training process; with ``envs > 1``
each copy runs in its own worker process), its maps from a :class:`~baselines.rl.map_pool.MapPool`. The
policy is SB3's ``MultiInputPolicy`` with :class:`~baselines.rl.features.ChannelFeatures`. What the run
prints (the step budget rounded to whole rollouts, a progress display, the closing summary):
:mod:`baselines.rl.progress`. ``init_model`` starts the policy from a model file's weights
(:func:`baselines.rl.model_file.load_initial_weights`); a warm start by imitation runs :func:`_clone`, then
:func:`_dagger_round` per round. ``semi_mdp_tau_s`` discounts each transition by its mission seconds
(:mod:`baselines.rl.semi_mdp`).

Files in the output folder
--------------------------
``model.zip``
    The model with ``channel_env.json`` (:mod:`baselines.rl.model_file`); written after a warm start
    and rewritten at every checkpoint, so a run cut off early still leaves the latest usable model.
``checkpoints/model_<steps>.zip``
    Every ``checkpoint_every`` agent-steps.
``stages/clone.zip``, ``stages/dagger_<K>.zip``
    With a warm start: the model after the clone and after each DAgger round, each with its env config
    (so any stage of ``eval.csv`` can be benchmarked or shipped, e.g. ``maskable_ppo:OUT/stages/dagger_2.zip``).
``eval.csv``
    Evaluation on the ``eval_maps`` (maps not trained on) after the clone and each DAgger round, at the
    start of PPO, every ``eval_every`` agent-steps and at the end: one deterministic episode per map
    and seed, columns ``timesteps, stage, wall_s, map, seed, mission_time_s, timed_out, found, valid``.
``train_episodes.csv``
    Every finished training episode (one row per env copy's mission): ``timesteps, wall_s,
    mission_time_s, team_return, timed_out, valid``.
``learning_curve.png``
    :func:`plot_learning_curve` of the two csv files.
``bc.json``
    With a behaviour-cloning warm start (:mod:`baselines.rl.imitation`): the demonstrations, the
    DAgger rounds (``dagger_iters``) and the fit per epoch.
``tb/``
    TensorBoard logs (``tensorboard --logdir OUT/tb``), with ``eval/*`` and ``mission/*`` scalars.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time

import numpy as np

from baselines import provenance
from baselines.rl import require
from baselines.rl.progress import TrainProgress, rollout_note, rollout_steps, summary
from baselines.rl.training_venv import make_venv, vector_supported  # noqa: F401  (public here too)

#: The packages a model file names.
_RL_PACKAGES = ("channel-env", "numpy", "gymnasium", "pettingzoo", "torch", "stable_baselines3", "sb3_contrib")

HYPERPARAMETERS = {"n_steps": 512, "batch_size": 256, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.995,
                   "gae_lambda": 0.95, "ent_coef": 0.01, "clip_range": 0.2}


def _append_csv(path, row: dict) -> None:
    new = not os.path.exists(path)
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def _limit_blas_threads() -> None:
    """One BLAS thread in this process: numpy may be loaded before ``OMP_NUM_THREADS`` could act, and
    OpenBLAS's spinning threads make a loaded machine many times slower for these small matrices."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def evaluate(model, maps, n_vehicles: int, env_options: dict, seeds=(0,), temperature: float = 0.0) -> list[dict]:
    """One episode per map and seed with ``model`` (an SB3 model or an :class:`agents.learned_net.PolicyNetwork`)
    acting for every vehicle (deterministic; with ``temperature`` > 0 sampled, see
    :class:`agents.learned.LearnedPolicy`)."""
    import channel_env
    from agents.learned import LearnedPolicy, as_network
    from agents.runner import run_episode

    model = as_network(model)   # the actor, copied once for every mission below
    rows = []
    for name in maps:
        env = channel_env.parallel_env(scenario=name, n_vehicles=n_vehicles, **env_options)
        try:
            for s in seeds:
                r = run_episode(env, LearnedPolicy, seed=int(s), model=model, temperature=temperature)
                rows.append({"map": name, "seed": int(s), "mission_time_s": r.mission_time_s,
                             "timed_out": r.timed_out, "found": r.found, "valid": r.valid})
        finally:
            env.close()
    return rows


def _evaluate_to_csv(model, cfg: dict, out: str, t_start: float, timesteps: int, stage: str) -> list[dict]:
    """:func:`evaluate` on the run's held-out maps, appended to ``eval.csv`` (``stage``: ``clone``,
    ``dagger K`` or ``ppo``)."""
    rows = evaluate(model, cfg["eval_maps"], cfg["vehicles"], cfg["env_options"], cfg["eval_seeds"])
    for r in rows:
        _append_csv(os.path.join(out, "eval.csv"), {"timesteps": timesteps, "stage": stage,
                                                    "wall_s": round(time.time() - t_start, 1), **r})
    return rows


def _save_stage(model, out: str, meta: dict, stage: str, t_start: float) -> str:
    """``OUT/stages/STAGE.zip``: the model after an imitation stage, with its env config."""
    from baselines.rl.model_file import write_meta

    os.makedirs(os.path.join(out, "stages"), exist_ok=True)
    path = os.path.join(out, "stages", f"{stage}.zip")
    model.save(path)
    write_meta(path, {**meta, "train": {**meta["train"], "stage": stage, "timesteps_done": 0,
                                        "wall_s": time.time() - t_start}})
    return path


def _plot_stages(ax, rows, bc_json=None) -> None:
    """The imitation stages' held-out evaluations (mean mission time, timeouts) in order, and the mean
    of each DAgger round's own missions (training maps, partly driven by the clone) from ``bc.json``."""
    stages = list(dict.fromkeys(r["stage"] for r in rows))
    mean = [np.mean([float(r["mission_time_s"]) for r in rows if r["stage"] == s]) for s in stages]
    tout = [sum(r["timed_out"] == "True" for r in rows if r["stage"] == s) for s in stages]
    ax.plot(range(len(stages)), mean, "o-", label="held-out maps, the clone driving (timeouts at the limit)")
    for k, (m, t) in enumerate(zip(mean, tout)):
        ax.annotate(f"{t} t/o", (k, m), fontsize=7)
    if bc_json and os.path.exists(bc_json):
        with open(bc_json) as f:
            rounds = json.load(f).get("dagger") or []
        xs = [stages.index(f"dagger {k + 1}") for k in range(len(rounds)) if f"dagger {k + 1}" in stages]
        if xs:
            ax.plot(xs, [r["mean_mission_time_s"] for r in rounds[:len(xs)]], "s--",
                    label="DAgger missions (training maps, clone driving 1 - beta of the moves)")
    ax.set_xticks(range(len(stages)), stages, fontsize=7)
    ax.legend(fontsize=7)
    ax.set(xlabel="stage", ylabel="mission time (s)", title="held-out maps: imitation stages")


def _plot_training_episodes(ax, rows, steps: int) -> str | None:
    """The training episodes' mission times; with none, a note saying why the panel is empty (returned)."""
    ax.set(xlabel="agent-steps", ylabel="mission time (s)", title="training episodes")
    if not rows:
        note = (f"no training episode ended in the {steps:,} agent-steps of PPO\n(a mission lasted longer than "
                "the run)" if steps else "no training episodes\n(no PPO: timesteps 0)")
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=8)
        return note
    x = np.array([float(r["timesteps"]) for r in rows])
    y = np.array([float(r["mission_time_s"]) for r in rows])
    ax.plot(x, y, ".", alpha=0.3, label="episode")
    k = max(1, min(20, len(y) // 5))
    if len(y) >= k:
        ax.plot(x[k - 1:], np.convolve(y, np.ones(k) / k, mode="valid"), "-", label=f"mean of {k}")
    ax.legend()
    return None


def plot_learning_curve(out, path=None, title: str = "") -> str:
    """``learning_curve.png`` from ``eval.csv`` and ``train_episodes.csv`` of the run folder ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = path or os.path.join(out, "learning_curve.png")
    ep = os.path.join(out, "eval.csv")
    erows = []
    if os.path.exists(ep):
        with open(ep) as f:
            erows = list(csv.DictReader(f))
    imitation = [r for r in erows if r.get("stage", "ppo") != "ppo"]
    erows = [r for r in erows if r.get("stage", "ppo") == "ppo"]
    tp = os.path.join(out, "train_episodes.csv")
    ppo = bool(erows) or os.path.exists(tp)
    n = (1 if imitation else 0) + (2 if ppo or not imitation else 0)
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4), squeeze=False)
    axes = list(axes[0])
    if imitation:
        _plot_stages(axes.pop(0), imitation, os.path.join(out, "bc.json"))
    if not axes:
        return _save_figure(fig, path, title)
    a1, a2 = axes
    rows = []
    if os.path.exists(tp):
        with open(tp) as f:
            rows = list(csv.DictReader(f))
    _plot_training_episodes(a1, rows, max((int(r["timesteps"]) for r in erows), default=0))
    if erows:
        steps = sorted({int(r["timesteps"]) for r in erows})
        mean = [np.mean([float(r["mission_time_s"]) for r in erows if int(r["timesteps"]) == s]) for s in steps]
        tout = [sum(r["timed_out"] == "True" for r in erows if int(r["timesteps"]) == s) for s in steps]
        a2.plot(steps, mean, "o-", label="mean mission time")
        for s, m, t in zip(steps, mean, tout):
            if t:
                a2.annotate(f"{t} t/o", (s, m), fontsize=7)
        a2.legend()
    a2.set(xlabel="agent-steps", ylabel="mission time (s)", title="held-out maps: PPO")
    return _save_figure(fig, path, title)


def _save_figure(fig, path: str, title: str) -> str:
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _callback(cfg: dict, out: str, meta: dict, t_start: float):
    from stable_baselines3.common.callbacks import BaseCallback

    from baselines.rl.model_file import write_meta

    class Run(BaseCallback):
        """Checkpoints, evaluation, episode log, progress display and the wall-clock budget."""

        def _on_training_start(self):
            self.next_ckpt = cfg["checkpoint_every"]
            self.next_eval = cfg["eval_every"]
            total = rollout_steps(cfg["timesteps"], self.model.n_steps, self.model.n_envs)
            self.progress = TrainProgress(total) if cfg["progress"] else None
            self.episodes = self.found = 0
            self.returns = np.zeros(self.training_env.num_envs)
            self.last_eval, self.eval_rows = None, []
            self.evaluate()

        def save(self):
            os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
            path = os.path.join(out, "checkpoints", f"model_{self.num_timesteps}.zip")
            self.model.save(path)
            m = dict(meta)
            m["train"] = {**meta["train"], "timesteps_done": int(self.num_timesteps),
                          "wall_s": time.time() - t_start}
            write_meta(path, m)
            tmp = os.path.join(out, "model.zip.tmp")
            with open(path, "rb") as src, open(tmp, "wb") as dst:
                dst.write(src.read())
            os.replace(tmp, os.path.join(out, "model.zip"))

        def evaluate(self):
            self.last_eval = self.num_timesteps
            if not cfg["eval_maps"]:
                return
            rows = self.eval_rows = _evaluate_to_csv(self.model, cfg, out, t_start, self.num_timesteps, "ppo")
            times = [r["mission_time_s"] for r in rows]
            self.logger.record("eval/mission_time_s", float(np.mean(times)))
            self.logger.record("eval/timeouts", int(sum(r["timed_out"] for r in rows)))
            self.logger.record("eval/valid", float(np.mean([r["valid"] for r in rows])))

        def _on_step(self) -> bool:
            rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
            buffer = self.model.rollout_buffer
            if hasattr(buffer, "record_durations"):   # the semi-MDP discount: before SB3 adds this step
                buffer.record_durations([info["dt_s"] for info in infos])
            self.returns += rewards
            venv = self.training_env.unwrapped
            for j, a in enumerate(venv.offsets):
                if dones[a] and infos[a].get("mission_over", True):  # not a vehicle failing alone
                    info = infos[a]
                    row = {"timesteps": self.num_timesteps, "wall_s": round(time.time() - t_start, 1),
                           "mission_time_s": info.get("mission_time_s"), "team_return": float(self.returns[a]),
                           "timed_out": bool(info.get("TimeLimit.truncated")), "valid": bool(info.get("valid"))}
                    _append_csv(os.path.join(out, "train_episodes.csv"), row)
                    self.episodes += 1
                    self.found += row["valid"]
                    if self.progress is not None:
                        self.progress.episode(row["valid"])
                    self.logger.record_mean("mission/time_s", float(row["mission_time_s"]))
                    self.logger.record_mean("mission/valid", float(row["valid"]))
            self.returns[dones] = 0.0
            if self.progress is not None:
                self.progress.update(self.num_timesteps)
            if self.num_timesteps >= self.next_ckpt:
                self.save()
                self.next_ckpt += cfg["checkpoint_every"]
            if self.num_timesteps >= self.next_eval:
                self.evaluate()
                self.next_eval += cfg["eval_every"]
            if cfg["max_wall_s"] is not None and time.time() - t_start > cfg["max_wall_s"]:
                print(f"wall-clock budget {cfg['max_wall_s']:.0f} s reached at {self.num_timesteps} agent-steps",
                      flush=True)
                return False
            return True

        def _on_training_end(self):
            if self.progress is not None:
                self.progress.close()

    return Run()


def build_model(cfg: dict, venv):
    """A fresh PPO / MaskablePPO on ``venv`` with :data:`HYPERPARAMETERS` and the extractor of the env's
    observation layout: :class:`ChannelFeatures` (v0) or :class:`ChannelActionFeatures` (v1)."""
    from baselines.rl.features import ChannelActionFeatures, ChannelFeatures

    if cfg["algorithm"] == "maskable_ppo":
        require("sb3_contrib")
        from sb3_contrib import MaskablePPO as Algo
    else:
        from stable_baselines3 import PPO as Algo
    from channel_env.config import make_config

    env_cfg = make_config(cfg["env_options"])
    hp = {**HYPERPARAMETERS, **cfg.get("hyperparameters", {})}
    hp["batch_size"] = min(hp["batch_size"], hp["n_steps"] * venv.num_envs)
    grids = {"window": env_cfg["window"], "summary": env_cfg["summary_cells"]}
    if env_cfg["observation"] == "v1":
        extractor, kwargs = ChannelActionFeatures, {**grids, "grids": bool(cfg.get("network_grids", False))}
    else:
        extractor, kwargs = ChannelFeatures, grids
    policy_kwargs = {"features_extractor_class": extractor, "features_extractor_kwargs": kwargs,
                     "net_arch": {"pi": [64], "vf": [64]}}
    tb = os.path.join(cfg["out"], "tb") if cfg["tensorboard"] else None
    if cfg.get("semi_mdp_tau_s") is not None:   # the discount per transition (baselines.rl.semi_mdp)
        from baselines.rl.semi_mdp import semi_mdp_buffer_class

        hp["rollout_buffer_class"] = semi_mdp_buffer_class(cfg["algorithm"])
        hp["rollout_buffer_kwargs"] = {"tau_s": float(cfg["semi_mdp_tau_s"])}
    return Algo("MultiInputPolicy", venv, policy_kwargs=policy_kwargs, seed=cfg["seed"], device="cpu",
                tensorboard_log=tb, verbose=0, **hp)


def _collect(model, cfg: dict, episodes: int, seed: int, **dagger):
    """Imitation missions of the run's scripted policy (:func:`baselines.rl.imitation.collect`)."""
    from baselines.rl.imitation import collect

    return collect(cfg["bc_policy"], cfg["maps"], min_cell_m=cfg["min_cell_m"],
                   vehicles=cfg.get("bc_vehicles") or [cfg["vehicles"]], env_options=cfg["env_options"],
                   episodes=episodes, seed=seed, gamma=model.gamma, options=cfg.get("bc_options"), **dagger)


def _after_stage(model, cfg: dict, out: str, meta: dict, t_start: float, stage: str) -> list[dict]:
    """Save an imitation stage (``stages/STAGE.zip``) and evaluate it on the held-out maps."""
    _save_stage(model, out, meta, stage.replace(" ", "_"), t_start)
    return _evaluate_to_csv(model, cfg, out, t_start, 0, stage) if cfg["eval_maps"] else []


def _clone(model, cfg: dict, out: str, meta: dict, t_start: float):
    """The behaviour-cloning stage: ``(data, history, eval rows)``."""
    from baselines.rl.imitation import pretrain

    t0 = time.time()
    data = _collect(model, cfg, cfg["bc_episodes"], cfg["seed"])
    print(f"bc: {len(data['action'])} decisions from {data['episodes']} {cfg['bc_policy']} missions "
          f"(mean {data['mean_mission_time_s']:.0f} s) in {time.time() - t0:.0f} s", flush=True)
    history = pretrain(model, data, epochs=cfg["bc_epochs"], seed=cfg["seed"])
    return data, history, _after_stage(model, cfg, out, meta, t_start, "clone")


def _dagger_round(model, cfg: dict, out: str, meta: dict, t_start: float, k: int, data: dict):
    """DAgger round ``k`` (0-based; Ross et al. 2011): missions where the clone drives with probability
    1 - beta, beta = 0.5^(k+1), labelled by the scripted policy; refit on everything so far.
    Returns ``(data, round record, history, eval rows)``."""
    from baselines.rl.imitation import merge, pretrain

    t1, beta = time.time(), 0.5 ** (k + 1)
    new = _collect(model, cfg, cfg["dagger_episodes"], cfg["seed"] + 1000 * (k + 1), learner=model, beta=beta)
    data = merge(data, new)
    print(f"dagger {k + 1}/{cfg['dagger_iters']}: beta {beta:g}, {len(new['action'])} decisions from "
          f"{new['episodes']} missions (mean {new['mean_mission_time_s']:.0f} s); refit on "
          f"{len(data['action'])}", flush=True)
    h = pretrain(model, data, epochs=cfg["bc_epochs"], seed=cfg["seed"] + k + 1)
    record = {"beta": beta, "episodes": new["episodes"], "decisions": int(len(new["action"])),
              "mean_mission_time_s": new["mean_mission_time_s"], "final": h[-1], "wall_s": time.time() - t1}
    return data, record, h, _after_stage(model, cfg, out, meta, t_start, f"dagger {k + 1}")


def _warm_start(model, cfg: dict, out: str, meta: dict, t_start: float) -> list[dict]:
    """The imitation stages (clone, then ``dagger_iters`` DAgger rounds), recorded in ``meta`` and
    ``bc.json``; the warm-started model saved as ``model.zip``. Returns the last stage's eval rows."""
    from baselines.rl.model_file import write_meta

    t0 = time.time()
    data, history, rows = _clone(model, cfg, out, meta, t_start)
    rounds = []
    for k in range(cfg.get("dagger_iters", 0)):
        data, record, h, rows = _dagger_round(model, cfg, out, meta, t_start, k, data)
        rounds.append(record)
        history += h
    meta["train"]["bc"] = {"policy": cfg["bc_policy"], "options": cfg.get("bc_options") or {},
                           "vehicles": cfg.get("bc_vehicles") or [cfg["vehicles"]],
                           "episodes": data["episodes"],
                           "decisions": int(len(data["action"])), "epochs": cfg["bc_epochs"],
                           "demo_mean_mission_time_s": data["mean_mission_time_s"],
                           "dagger": rounds, "final": history[-1] if history else None,
                           "wall_s": time.time() - t0}
    with open(os.path.join(out, "bc.json"), "w") as f:
        json.dump(meta["train"]["bc"] | {"history": history}, f, indent=2)
    # the warm-started model is usable on its own: save it before PPO (a run cut off later keeps it)
    model.save(os.path.join(out, "model.zip"))
    write_meta(os.path.join(out, "model.zip"), {**meta, "train": {**meta["train"], "timesteps_done": 0,
                                                                 "wall_s": time.time() - t_start}})
    return rows


def _run_ppo(model, cfg: dict, out: str, meta: dict, t_start: float):
    """PPO for ``cfg["timesteps"]`` (rounded up to whole rollouts, said first): the callback."""
    note = rollout_note(cfg["timesteps"], model.n_steps, model.n_envs, cfg["vehicles"], cfg["envs"])
    if note:
        print(note, flush=True)
    cb = _callback(cfg, out, meta, t_start)
    try:
        model.learn(total_timesteps=cfg["timesteps"], callback=cb, tb_log_name="run")
    except KeyboardInterrupt:  # Ctrl-C: keep what was learned (the final model below)
        if getattr(cb, "progress", None) is not None:
            cb.progress.close()
        print(f"interrupted at {model.num_timesteps} agent-steps; saving the model", file=sys.stderr)
    cb.save()
    if cb.last_eval != model.num_timesteps:
        cb.evaluate()  # the curve's last point is the final model
    return cb


def train(cfg: dict) -> str:
    """Run one training; returns the path of ``model.zip``. ``cfg``: the keys of
    :data:`baselines.rl.train_config.TRAIN_SETTINGS` (defaults filled in, checked)."""
    from baselines.rl.train_config import check_train_config

    cfg = check_train_config(cfg, name=lambda k: f"training config {k!r}")
    require("torch", "stable_baselines3")
    import torch

    from agents.learned_net import PolicyNetwork
    from baselines.rl.model_file import recorded_config, write_meta
    from channel_env.config import make_config

    torch.set_num_threads(cfg["torch_threads"])
    _limit_blas_threads()
    out = cfg["out"]
    os.makedirs(out, exist_ok=True)
    env_cfg = make_config({**cfg["env_options"], "n_vehicles": cfg["vehicles"]})
    t_start = time.time()
    venv = make_venv(cfg)
    cb, rows = None, []
    try:
        model = build_model(cfg, venv)
        meta = {"algorithm": cfg["algorithm"], "env_config": recorded_config(env_cfg),
                "observation_size": int(venv.observation_space["observation"].shape[0]),
                "network": PolicyNetwork.from_sb3(model.policy).spec,
                "train": {"command": cfg.get("command"), "seed": cfg["seed"], "vehicles": cfg["vehicles"],
                          "maps": [str(m) for m in cfg["maps"]], "min_cell_m": cfg["min_cell_m"],
                          "envs": cfg["envs"], "env_workers": cfg["env_workers"],
                          "torch_threads": cfg["torch_threads"], "timesteps": cfg["timesteps"], "eval_maps": cfg["eval_maps"],
                          "semi_mdp_tau_s": cfg.get("semi_mdp_tau_s"),
                          "hyperparameters": {**HYPERPARAMETERS, **cfg.get("hyperparameters", {})},
                          "python": sys.version.split()[0], "versions": provenance.versions(_RL_PACKAGES)}}
        if cfg.get("init_model"):
            from baselines.rl.model_file import load_initial_weights

            load_initial_weights(model, cfg["init_model"], env_cfg)
            meta["train"]["init_model"] = os.path.abspath(cfg["init_model"])
        if cfg.get("bc_policy"):
            rows = _warm_start(model, cfg, out, meta, t_start)
        with open(os.path.join(out, "train_config.json"), "w") as f:
            json.dump({k: v for k, v in cfg.items()}, f, indent=2, default=str)
        if cfg["timesteps"] > 0:
            cb = _run_ppo(model, cfg, out, meta, t_start)
            rows = cb.eval_rows
        else:  # imitation only (timesteps 0): the warm-started model is the model
            model.save(os.path.join(out, "model.zip"))
    finally:
        venv.close()
    path = os.path.join(out, "model.zip")
    m = dict(meta)
    m["train"] = {**meta["train"], "timesteps_done": int(model.num_timesteps), "wall_s": time.time() - t_start}
    write_meta(path, m)
    plot_learning_curve(out, title=f"{cfg['algorithm']}, {cfg['vehicles']} vehicles, seed {cfg['seed']}, "
                                   f"estimator {env_cfg['estimator']}")
    print(summary(wall_s=time.time() - t_start, steps=int(model.num_timesteps), episodes=cb.episodes if cb else 0,
                  found=cb.found if cb else 0, eval_rows=rows, max_time_s=env_cfg["max_time_s"]), flush=True)
    return path
