"""Onboard estimators (config key ``estimator``): registry and factory.

| name | what | default fusion |
|---|---|---|
| ``cell_kalman`` | independent Gaussian per cell | ``share_soundings`` |
| ``fast_gpr`` | the paper's Fast GPR (bagged subsets, Das et al.) | ``mdkc`` |
| ``exact_gp`` | exact GP posterior, sparse and incremental | ``mdkc`` |
"""

from __future__ import annotations

import importlib

from channel_env.onboard.estimators.base import Estimator

_REGISTRY = {
    "cell_kalman": ("channel_env.onboard.estimators.cell_kalman", "CellKalman"),
    "fast_gpr": ("channel_env.onboard.estimators.fast_gpr", "FastGPR"),
    "exact_gp": ("channel_env.onboard.estimators.exact_gp", "ExactGP"),
}

#: Classes registered as objects (a class defined in a test or a script need not be importable by name).
_CLASSES: dict = {}


def register_estimator(name: str, target) -> None:
    """Register a estimator under ``name`` (config key ``estimator``): a :class:`Estimator` subclass, or
    ``"module:Class"`` loaded on first use. Registered names are what the contract tests
    (``tests/test_estimator_contract.py``) run over; a registration made at run time reaches the
    benchmark's worker processes only where they import the module that makes it (put it in a module
    the policy or scenario imports, or run with ``--workers 1``)."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a estimator name must be a non-empty str, got {name!r}")
    if isinstance(target, str):
        mod, sep, cls = target.partition(":")
        if not sep or not mod or not cls:
            raise ValueError(f"estimator target {target!r} must be 'module:Class' or a Estimator subclass")
        _REGISTRY[name] = (mod, cls)
        _CLASSES.pop(name, None)
        return
    if not (isinstance(target, type) and issubclass(target, Estimator)):
        raise TypeError(f"estimator target must be a Estimator subclass or 'module:Class', got {target!r}")
    _REGISTRY[name] = (target.__module__, target.__qualname__)
    _CLASSES[name] = target


def estimator_names() -> list[str]:
    return list(_REGISTRY)


def estimator_class(name: str) -> type[Estimator]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown estimator {name!r}; choose one of {estimator_names()}")
    if name in _CLASSES:
        return _CLASSES[name]
    mod, cls = _REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)


def make_estimator(name: str, geometry, **kwargs) -> Estimator:
    return estimator_class(name)(geometry, **kwargs)


__all__ = ["Estimator", "estimator_class", "estimator_names", "register_estimator", "make_estimator"]
