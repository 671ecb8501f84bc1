"""The one place a policy spec becomes a :class:`~agents.base.VehiclePolicy` for the bridge.

:func:`load_policy` takes the mission's ``policy.name``: a name from ``agents.POLICIES``
(``pbacs``, ``ucb``, ``mvi``, ``lawnmower``, ``random``) is built with ``policy.options`` exactly as
the env's team builds it; ``KIND:PATH`` (a learned model, e.g. ``maskable_ppo:runs/model.zip``) is
handed to :func:`agents.learned.load_vehicle_policy` (``kind, path, ctx, **options``), which returns a
:class:`~agents.learned.LearnedPolicy` whose ``act(obs, t)`` reads ``obs["observation"]`` (built with
the mission's ``onboard.window`` / ``summary_cells`` / ``observation``, which must match the model's training config)
and ``obs["action_mask"]``. The vehicle needs torch, not Stable-Baselines3 nor ``baselines``: the model
file's weights are read with ``torch.load(..., weights_only=True)`` and the network rebuilt from its
JSON record, so loading a model runs no code from it (:mod:`agents.learned_file`). A missing model
file, a file that is not a ``channel-train`` model of that kind, or a missing torch is a clear error.
"""

from __future__ import annotations

import importlib


class PolicyError(ValueError):
    """A policy spec that cannot be loaded; the message says why."""


def split_spec(spec: str) -> tuple[str, str | None]:
    """``"pbacs"`` -> ("pbacs", None); ``"ppo:models/a.zip"`` -> ("ppo", "models/a.zip")."""
    if not isinstance(spec, str) or not spec:
        raise PolicyError(f"policy must be a name or KIND:PATH, got {spec!r}")
    kind, sep, path = spec.partition(":")
    if sep and not path:
        raise PolicyError(f"policy {spec!r}: KIND:PATH needs a path after the colon")
    return kind, (path if sep else None)


def check_spec(spec: str) -> None:
    """Validate without building (``channel-bridge --check``): a known scripted name, or a learned
    spec whose model file exists, is a ``channel-train`` model of that kind, and torch is importable."""
    kind, path = split_spec(spec)
    if path is None:
        from agents import POLICIES

        if kind not in POLICIES:
            raise PolicyError(f"unknown policy {kind!r}; choose one of {sorted(POLICIES)} or KIND:PATH")
        return
    import os

    if not os.path.isfile(path):
        raise PolicyError(f"policy {spec!r}: no model file at {path!r}")
    from agents.learned_file import check_kind

    try:
        check_kind(spec)
    except ValueError as e:
        raise PolicyError(str(e)) from None
    _learned_loader(spec)


def _learned_loader(spec: str):
    from agents.learned import TORCH_HINT, load_vehicle_policy

    try:
        importlib.import_module("torch")
    except ImportError as e:
        raise PolicyError(f"policy {spec!r}: {TORCH_HINT} ({e})") from None
    return load_vehicle_policy


def load_policy(spec: str, ctx, options: dict | None = None):
    """Build the policy ``spec`` for the vehicle context ``ctx`` (see the module docstring)."""
    options = dict(options or {})
    kind, path = split_spec(spec)
    if path is not None:
        try:
            return _learned_loader(spec)(kind, path, ctx, **options)
        except ValueError as e:  # not a model of that kind, a bad option value
            raise PolicyError(f"policy {spec!r}: {e}") from None
    from agents import POLICIES

    if kind not in POLICIES:
        raise PolicyError(f"unknown policy {kind!r}; choose one of {sorted(POLICIES)} or KIND:PATH")
    try:
        return POLICIES[kind](ctx, **options)
    except TypeError as e:
        raise PolicyError(f"policy {kind!r}: bad policy.options ({e})") from None
