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


def estimator_names() -> list[str]:
    return list(_REGISTRY)


def estimator_class(name: str) -> type[Estimator]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown estimator {name!r}; choose one of {estimator_names()}")
    mod, cls = _REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)


def make_estimator(name: str, geometry, **kwargs) -> Estimator:
    return estimator_class(name)(geometry, **kwargs)


__all__ = ["Estimator", "estimator_class", "estimator_names", "make_estimator"]
