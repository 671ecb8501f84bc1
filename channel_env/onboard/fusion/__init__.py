"""Map fusions (config key ``fusion``; ``None`` = the estimator's default).

| name | what |
|---|---|
| ``share_soundings`` | raw accepted soundings shared with ids, applied once; map every ``map_period_s`` |
| ``mdkc`` | the paper's modified decentralized Kalman consensus (eqs. 3-5) |
"""

from __future__ import annotations

import importlib

from channel_env.onboard.fusion.base import Fusion

_REGISTRY = {
    "share_soundings": ("channel_env.onboard.fusion.share_soundings", "ShareSoundings"),
    "mdkc": ("channel_env.onboard.fusion.mdkc", "MDKC"),
}

#: Classes registered as objects (a class defined in a test or a script need not be importable by name).
_CLASSES: dict = {}


def register_fusion(name: str, target) -> None:
    """Register a fusion under ``name`` (config key ``fusion``): a :class:`Fusion` subclass, or
    ``"module:Class"`` loaded on first use. Registered names are what the contract tests
    (``tests/test_estimator_contract.py``) run over; a registration made at run time reaches the
    benchmark's worker processes only where they import the module that makes it (put it in a module
    the policy or scenario imports, or run with ``--workers 1``)."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a fusion name must be a non-empty str, got {name!r}")
    if isinstance(target, str):
        mod, sep, cls = target.partition(":")
        if not sep or not mod or not cls:
            raise ValueError(f"fusion target {target!r} must be 'module:Class' or a Fusion subclass")
        _REGISTRY[name] = (mod, cls)
        _CLASSES.pop(name, None)
        return
    if not (isinstance(target, type) and issubclass(target, Fusion)):
        raise TypeError(f"fusion target must be a Fusion subclass or 'module:Class', got {target!r}")
    _REGISTRY[name] = (target.__module__, target.__qualname__)
    _CLASSES[name] = target


def fusion_names() -> list[str]:
    return list(_REGISTRY)


def fusion_class(name: str) -> type[Fusion]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown fusion {name!r}; choose one of {fusion_names()}")
    if name in _CLASSES:
        return _CLASSES[name]
    mod, cls = _REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)


__all__ = ["Fusion", "fusion_class", "fusion_names", "register_fusion"]
