"""Map fusions (config key ``fusion``; ``None`` = the estimator's default).

| name | what |
|---|---|
| ``share_soundings`` | raw accepted soundings shared with ids, applied once; map every ``map_period_s`` |
| ``mdkc`` | the paper's modified decentralized Kalman consensus (eqs. 3-5) |
"""

from __future__ import annotations

from channel_env.onboard.fusion.base import Fusion
from channel_env.onboard.registry import Registry

#: The registry (:mod:`channel_env.onboard.registry`); use the functions below.
REGISTRY = Registry("fusion", Fusion, {
    "share_soundings": "channel_env.onboard.fusion.share_soundings:ShareSoundings",
    "mdkc": "channel_env.onboard.fusion.mdkc:MDKC",
})


#: ``register_fusion(name, target)``: a :class:`Fusion` subclass or ``"module:Class"`` under ``name``
#: (config key ``fusion``); the contract tests (``tests/test_estimator_contract.py``) run over every name.
register_fusion = REGISTRY.register
fusion_names = REGISTRY.names
fusion_class = REGISTRY.get


__all__ = ["Fusion", "fusion_class", "fusion_names", "register_fusion"]
