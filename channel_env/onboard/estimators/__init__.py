"""Onboard estimators (config key ``estimator``): registry and factory.

| name | what | default fusion |
|---|---|---|
| ``cell_kalman`` | independent Gaussian per cell | ``share_soundings`` |
| ``fast_gpr`` | the paper's Fast GPR (bagged subsets, Das et al.) | ``mdkc`` |
| ``exact_gp`` | exact GP posterior, sparse and incremental | ``mdkc`` |
"""

from __future__ import annotations

from channel_env.onboard.estimators.base import Estimator
from channel_env.onboard.registry import Registry

#: The registry (:mod:`channel_env.onboard.registry`); use the functions below.
REGISTRY = Registry("estimator", Estimator, {
    "cell_kalman": "channel_env.onboard.estimators.cell_kalman:CellKalman",
    "fast_gpr": "channel_env.onboard.estimators.fast_gpr:FastGPR",
    "exact_gp": "channel_env.onboard.estimators.exact_gp:ExactGP",
})


#: ``register_estimator(name, target)``: a :class:`Estimator` subclass or ``"module:Class"`` under ``name``
#: (config key ``estimator``); the contract tests (``tests/test_estimator_contract.py``) run over every name.
register_estimator = REGISTRY.register
estimator_names = REGISTRY.names
estimator_class = REGISTRY.get


def make_estimator(name: str, geometry, **kwargs) -> Estimator:
    return estimator_class(name)(geometry, **kwargs)


__all__ = ["Estimator", "estimator_class", "estimator_names", "register_estimator", "make_estimator"]
