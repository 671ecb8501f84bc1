"""Behaviour-cloning warm start: ``channel-train --bc-policy pbacs --bc-episodes N``.

PPO from scratch spends its first episodes wandering to the 8000 s time limit (a few thousand
agent-steps each, on a CPU where one agent-step costs milliseconds), so within a CPU budget of an
hour or two it sees few finished missions. A warm start shortens that: a scripted team
(``agents.POLICIES``, e.g. ``pbacs``) runs ``episodes`` missions on the training maps
(:class:`~baselines.rl.map_pool.MapPool`, seeded from the run's seed), every decision of every
vehicle is recorded as ``(its own observation, its mask, the move it made)``, with the discounted
team return from that step (``gamma`` per env step, as PPO's), and the PPO policy is fitted to them:
cross-entropy of the move under the masked action distribution plus the squared error of the value
head. PPO then trains on from those weights. The demonstrations use only what each vehicle
observes; the scripted policy's own state (proposals, timers, its vehicle index) is not in the
observation, so the clone is an approximation that PPO refines.

:func:`collect` gathers the data (observations stored as float16: the channels are clipped to
[-5, 5]); :func:`pretrain` fits the model and returns its accuracy and losses per epoch.
"""

from __future__ import annotations

import numpy as np


def collect(policy: str, maps, *, min_cell_m, vehicles, env_options: dict, episodes: int, seed: int,
            gamma: float, max_samples: int = 200_000, learner=None, beta: float = 1.0,
            options: dict | None = None) -> dict:
    """Run ``episodes`` missions of ``policy`` (with its ``options``) and return the arrays ``obs, mask,
    action, ret`` (and ``episode_vehicles``, the team size of each mission).

    ``vehicles``: the team size, or a list of them taken in turn, mission by mission (the observation
    has the same shape for every team size, so one policy can learn from all of them).

    With ``learner`` (an SB3 model or an :class:`agents.learned_net.PolicyNetwork`) the missions are DAgger's: at each decision the vehicle makes the
    scripted policy's move with probability ``beta`` and the learner's most probable legal move
    otherwise, and the scripted move is recorded either way (the scripted policy runs in the shadow
    of every vehicle and plans from the pose the vehicle is really in)."""
    import agents
    from agents.team import make_team
    from baselines.rl.map_pool import MapPool

    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta!r}")
    if learner is not None:
        from agents.learned import as_network, masked_action

        learner = as_network(learner)   # the actor, once per call (the learner does not change here)
    sizes = [int(vehicles)] if np.ndim(vehicles) == 0 else [int(n) for n in vehicles]
    if not sizes or min(sizes) < 1:
        raise ValueError(f"vehicles must be a team size >= 1 or a non-empty list of them, got {vehicles!r}")
    cls = agents.policy_class(policy)
    pools = {n: MapPool(maps, min_cell_m=min_cell_m, n_vehicles=n, **env_options) for n in dict.fromkeys(sizes)}
    ss = np.random.SeedSequence([int(seed), 0xBC])
    seeds = ss.generate_state(episodes)
    mix = np.random.default_rng(ss.spawn(1)[0])
    obs_l, mask_l, act_l, ret_l, stats, team_sizes = [], [], [], [], [], []
    try:
        for ep, s in enumerate(seeds):
            env = pools[sizes[ep % len(sizes)]]
            team_sizes.append(sizes[ep % len(sizes)])
            obs, infos = env.reset(seed=int(s))
            team = make_team(env, cls, np.random.SeedSequence([int(s), 0x5EED]), **(options or {}))
            step_of, rewards = [], []
            while env.agents:
                t = env.unwrapped.mission_time_s
                actions = team.actions(obs, infos, t)
                for a in env.agents:
                    if infos[a]["needs_action"]:
                        obs_l.append(obs[a]["observation"].astype(np.float16))
                        mask_l.append(obs[a]["action_mask"].copy())
                        act_l.append(actions[a])
                        step_of.append(len(rewards))
                        if learner is not None and mix.random() >= beta:
                            actions[a] = masked_action(learner, obs[a])
                obs, rew, terms, truncs, infos = env.step(actions)
                rewards.append(next(iter(rew.values())))
            g = np.zeros(len(rewards) + 1)
            for k in range(len(rewards) - 1, -1, -1):
                g[k] = rewards[k] + gamma * g[k + 1]
            ret_l.extend(g[step_of])
            stats.append(env.unwrapped.mission_time_s)
            if len(act_l) >= max_samples:
                break
    finally:
        for env in pools.values():
            env.close()
    return {"obs": np.stack(obs_l), "mask": np.stack(mask_l), "action": np.asarray(act_l, dtype=np.int64),
            "ret": np.asarray(ret_l, dtype=np.float32), "episodes": len(stats),
            "mean_mission_time_s": float(np.mean(stats)), "episode_vehicles": team_sizes}


def merge(a: dict, b: dict) -> dict:
    """Two :func:`collect` results as one data set (DAgger's aggregate)."""
    out = {k: np.concatenate([a[k], b[k]]) for k in ("obs", "mask", "action", "ret")}
    n = a["episodes"] + b["episodes"]
    out["episodes"] = n
    out["mean_mission_time_s"] = (a["mean_mission_time_s"] * a["episodes"] + b["mean_mission_time_s"] * b["episodes"]) / n
    out["episode_vehicles"] = list(a.get("episode_vehicles", [])) + list(b.get("episode_vehicles", []))
    return out


def pretrain(model, data: dict, *, epochs: int = 10, batch_size: int = 256, lr: float = 1e-3, seed: int = 0,
             log=print) -> list[dict]:
    """Fit ``model.policy`` (SB3 PPO or MaskablePPO) to ``data``; one dict of stats per epoch."""
    import torch

    policy = model.policy
    maskable = "action_masks" in policy.evaluate_actions.__code__.co_varnames
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    n = len(data["action"])
    history = []
    policy.set_training_mode(True)
    for ep in range(epochs):
        order = rng.permutation(n)
        tot = {"policy_loss": 0.0, "value_loss": 0.0, "accuracy": 0.0}
        for k in range(0, n, batch_size):
            idx = order[k:k + batch_size]
            obs = {"observation": torch.as_tensor(data["obs"][idx].astype(np.float32)),
                   "action_mask": torch.as_tensor(data["mask"][idx].astype(np.float32))}
            act = torch.as_tensor(data["action"][idx])
            ret = torch.as_tensor(data["ret"][idx])
            if maskable:
                values, logp, _ = policy.evaluate_actions(obs, act, action_masks=data["mask"][idx].astype(bool))
                dist = policy.get_distribution(obs, action_masks=data["mask"][idx].astype(bool))
            else:
                values, logp, _ = policy.evaluate_actions(obs, act)
                dist = policy.get_distribution(obs)
            ploss = -logp.mean()
            vloss = torch.nn.functional.mse_loss(values.flatten(), ret)
            loss = ploss + 0.5 * vloss
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
            opt.step()
            with torch.no_grad():
                logits = dist.distribution.logits.masked_fill(torch.as_tensor(data["mask"][idx] == 0), -1e9)
                acc = (logits.argmax(-1) == act).float().mean()
            w = len(idx) / n
            tot["policy_loss"] += ploss.item() * w
            tot["value_loss"] += vloss.item() * w
            tot["accuracy"] += float(acc) * w
        tot["epoch"] = ep + 1
        history.append(tot)
        log(f"bc epoch {ep + 1}/{epochs}: policy loss {tot['policy_loss']:.3f}, value loss {tot['value_loss']:.3f}, "
            f"accuracy {tot['accuracy']:.3f}")
    policy.set_training_mode(False)
    return history
