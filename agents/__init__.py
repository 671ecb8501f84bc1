"""agents: the paper's policies as decentralized scripted agents.

``POLICIES`` maps a name to its :class:`~agents.base.VehiclePolicy` class (loaded on first use):

| name | policy |
|---|---|
| ``lawnmower`` | boustrophedon strips, one per vehicle |
| ``ucb`` | myopic MDP, GP-UCB reward |
| ``mvi`` | myopic MDP, max-value information reward |
| ``pbacs`` | Proposal Based Adaptive Channel Search (Algorithm 1) |
| ``pursuit`` | channel pursuit: the most probable channel, its open cells split by claims (ours; ``docs/method.md``) |
| ``random`` | a random legal move (a floor) |

``register(name, "module:Class")`` adds one. ``run_episode(env, policy, seed=..., **options)`` runs a
mission and returns an :class:`~agents.runner.EpisodeResult`. A trained model (``ppo:PATH`` /
``maskable_ppo:PATH``, from ``channel-train``) acts through :class:`agents.learned.LearnedPolicy`
(torch only; the model file is read without unpickling, :mod:`agents.learned_file`).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping

from agents.base import VehicleContext, VehiclePolicy

_SPECS = {
    "lawnmower": "agents.lawnmower:LawnmowerPolicy",
    "ucb": "agents.mdp_policy:UCBPolicy",
    "mvi": "agents.mdp_policy:MVIPolicy",
    "pbacs": "agents.pbacs:PBACSPolicy",
    "pursuit": "agents.pursuit:PursuitPolicy",
    "random": "agents.random_policy:RandomPolicy",
}


class _Registry(Mapping):
    def __getitem__(self, name):
        if name not in _SPECS:
            raise KeyError(f"unknown policy {name!r}; registered: {sorted(_SPECS)}")
        mod, cls = _SPECS[name].split(":")
        return getattr(importlib.import_module(mod), cls)

    def __iter__(self):
        return iter(_SPECS)

    def __len__(self):
        return len(_SPECS)

    def __repr__(self):
        return f"POLICIES({sorted(_SPECS)})"


POLICIES = _Registry()


def register(name: str, spec) -> None:
    """Register a policy: ``spec`` is a VehiclePolicy subclass or ``"module:Class"``. The benchmark
    carries the spec of each run's policy to its worker processes (:func:`policy_spec`), which
    register it again, so the class must be importable there by that module name (a module on the
    path, or the script run as ``__main__`` behind an ``if __name__ == "__main__":`` guard)."""
    if isinstance(spec, type):
        _SPECS[name] = f"{spec.__module__}:{spec.__qualname__}"
    else:
        _SPECS[name] = str(spec)


def policy_spec(name: str) -> str:
    """The ``"module:Class"`` a registered policy name loads."""
    if name not in _SPECS:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(_SPECS)}")
    return _SPECS[name]


def policy_class(policy) -> type[VehiclePolicy]:
    if isinstance(policy, type) and issubclass(policy, VehiclePolicy):
        return policy
    if policy not in _SPECS:
        raise ValueError(f"unknown policy {policy!r}; choose one of {sorted(_SPECS)}")
    return POLICIES[policy]


def __getattr__(name):
    if name in ("run_episode", "EpisodeResult"):
        return getattr(importlib.import_module("agents.runner"), name)
    if name == "make_team":
        return importlib.import_module("agents.team").make_team
    raise AttributeError(name)


__all__ = ["POLICIES", "EpisodeResult", "VehicleContext", "VehiclePolicy", "make_team", "policy_class", "policy_spec",
           "register", "run_episode"]
