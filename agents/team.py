"""A team: one :class:`~agents.base.VehiclePolicy` per vehicle, built for an env.

The team reads from the env only what a vehicle has onboard: ``env.unwrapped.onboard(agent)``
(its own belief view), ``env.unwrapped.radio(agent)`` (its own radio), the map geometry in that view,
and the configured speed and time limit. :func:`make_team` builds it; :meth:`Team.actions` maps a
step's observations to the actions dict.
"""

from __future__ import annotations

import numpy as np

from agents.base import VehicleContext
from channel_env.kinematics import moves_for_config


class Team:
    def __init__(self, policies: dict):
        self.policies = policies

    def actions(self, obs: dict, infos: dict, t: float) -> dict:
        for a, p in self.policies.items():
            if a in obs:
                p.tick(obs[a], t)
        out = {}
        for a in obs:
            if infos[a]["needs_action"]:
                out[a] = int(self.policies[a].act(obs[a], t))
            else:
                out[a] = int(np.flatnonzero(obs[a]["action_mask"])[0])  # ignored by the env
        return out


def make_team(env, policy_cls, seed_seq: np.random.SeedSequence, **options) -> Team:
    """One policy per possible agent of a *reset* env, each with its own child Generator."""
    u = env.unwrapped
    names = tuple(u.possible_agents)
    views = {a: u.onboard(a) for a in names}
    geometry = views[names[0]].geometry
    cfg = u.config
    moves = moves_for_config(geometry.navigable, cfg, geometry.cell_size_m)  # each vehicle's own move model
    rngs = [np.random.default_rng(s) for s in seed_seq.spawn(len(names))]
    policies = {}
    for i, a in enumerate(names):
        ctx = VehicleContext(name=a, index=i, names=names, geometry=geometry, moves=moves[i], view=views[a],
                             radio=u.radio(a), rng=rngs[i], speed_mps=float(cfg["speed_mps"]),
                             max_time_s=float(cfg["max_time_s"]))
        policies[a] = policy_cls(ctx, **options)
    return Team(policies)
