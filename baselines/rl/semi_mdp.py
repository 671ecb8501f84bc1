"""The semi-MDP discount for PPO: each transition discounted by ``gamma ** (dt_s / tau_s)``.

The env's steps last different mission times (``infos["dt_s"]``: 8.33 s for a straight move with 20 m cells
at 2.4 m/s, 11.8 s diagonal, less when another vehicle's arrival ends the step, so the more vehicles the
shorter the steps). PPO's per-step ``gamma`` then discounts a mission second more with 4 vehicles than with
1, and more on small cells than on large. With ``semi_mdp_tau_s`` set (``channel-train --semi-mdp-tau-s``),
the transition ``t`` that lasted ``dt_t`` seconds is discounted by ``gamma_t = gamma ** (dt_t / tau_s)`` in
the GAE recursion (Sutton, Precup and Singh 1999's semi-MDP discount)::

    delta_t = r_t + gamma_t * V(s_{t+1}) * (1 - done_{t+1}) - V(s_t)
    A_t     = delta_t + gamma_t * lambda * (1 - done_{t+1}) * A_{t+1}

so the horizon is ``tau_s / (1 - gamma)`` mission seconds whatever the team size or cell size (1,667 s with
``gamma`` 0.995 and ``tau_s`` 8.33). ``lambda`` stays per step. Off (None, the default), ``gamma`` is per
step as in Stable-Baselines3. The value bootstrap SB3 adds at a time limit (``rewards += gamma * V(final)``,
inside ``collect_rollouts``) keeps the per-step ``gamma``: it is applied once per mission, at 8,000 s.

:func:`semi_mdp_buffer_class` gives the rollout buffer class for an algorithm; the training callback calls
:meth:`record_durations` on every step, before SB3 adds the step to the buffer (``BaseCallback.on_step``
runs between ``env.step`` and ``rollout_buffer.add``). A rollout with a step whose durations were never
recorded raises instead of silently falling back to the per-step discount.
"""

from __future__ import annotations

import numpy as np


class _SemiMdpMixin:
    """The discount per transition (see the module docstring); mixed into an SB3 Dict rollout buffer."""

    def __init__(self, *args, tau_s: float, **kwargs):
        tau_s = float(tau_s)
        if not np.isfinite(tau_s) or tau_s <= 0:
            raise ValueError(f"semi_mdp_tau_s must be a finite number of seconds > 0, got {tau_s}")
        self.tau_s = tau_s
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        self.discounts = np.full((self.buffer_size, self.n_envs), np.nan, dtype=np.float32)
        super().reset()

    def record_durations(self, dt_s) -> None:
        """The mission seconds each sub-environment's coming transition lasted (``(n_envs,)``)."""
        dt = np.asarray(dt_s, dtype=np.float64).reshape(-1)
        if dt.shape != (self.n_envs,) or not np.isfinite(dt).all() or (dt < 0).any():
            raise ValueError(f"record_durations needs {self.n_envs} finite durations >= 0 s, got {dt_s!r}")
        self.discounts[self.pos] = self.gamma ** (dt / self.tau_s)

    def compute_returns_and_advantage(self, last_values, dones: np.ndarray) -> None:
        if np.isnan(self.discounts).any():
            missing = sorted({int(s) for s in np.flatnonzero(np.isnan(self.discounts).any(axis=1))})
            raise RuntimeError(f"semi-MDP discount: no step durations recorded for rollout steps {missing[:5]} "
                               "(record_durations is called by channel-train's callback on every step)")
        last_values = last_values.clone().cpu().numpy().flatten()
        last_gae_lam = 0.0
        for step in reversed(range(self.buffer_size)):
            if step == self.buffer_size - 1:
                next_non_terminal = 1.0 - dones.astype(np.float32)
                next_values = last_values
            else:
                next_non_terminal = 1.0 - self.episode_starts[step + 1]
                next_values = self.values[step + 1]
            g = self.discounts[step]
            delta = self.rewards[step] + g * next_values * next_non_terminal - self.values[step]
            last_gae_lam = delta + g * self.gae_lambda * next_non_terminal * last_gae_lam
            self.advantages[step] = last_gae_lam
        self.returns = self.advantages + self.values


_BASES = {"maskable_ppo": ("sb3_contrib.common.maskable.buffers", "MaskableDictRolloutBuffer"),
          "ppo": ("stable_baselines3.common.buffers", "DictRolloutBuffer")}
_CLASSES: dict = {}


def semi_mdp_buffer_class(algorithm: str):
    """The rollout buffer class with the semi-MDP discount for ``algorithm`` (``maskable_ppo`` or ``ppo``;
    both take Dict observations here); pass ``rollout_buffer_kwargs={"tau_s": ...}`` with it. The class is
    this module's ``SemiMdpMaskableDictRolloutBuffer`` / ``SemiMdpDictRolloutBuffer`` (built on first use, so
    the module imports without sb3-contrib; a saved model names it by that path)."""
    import importlib

    if algorithm not in _BASES:
        raise ValueError(f"semi-MDP discount: algorithm {algorithm!r} is not one of {sorted(_BASES)}")
    if algorithm not in _CLASSES:
        module, name = _BASES[algorithm]
        base = getattr(importlib.import_module(module), name)
        cls = type(f"SemiMdp{name}", (_SemiMdpMixin, base), {"__doc__": _SemiMdpMixin.__doc__, "__module__": __name__})
        _CLASSES[algorithm] = cls
    return _CLASSES[algorithm]


def __getattr__(name: str):
    """``SemiMdpMaskableDictRolloutBuffer`` / ``SemiMdpDictRolloutBuffer`` (module attributes built on first use)."""
    for algorithm, (_, base) in _BASES.items():
        if name == f"SemiMdp{base}":
            return semi_mdp_buffer_class(algorithm)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
