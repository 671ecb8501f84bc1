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


def fusion_names() -> list[str]:
    return list(_REGISTRY)


def fusion_class(name: str) -> type[Fusion]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown fusion {name!r}; choose one of {fusion_names()}")
    mod, cls = _REGISTRY[name]
    return getattr(importlib.import_module(mod), cls)


__all__ = ["Fusion", "fusion_class", "fusion_names"]
