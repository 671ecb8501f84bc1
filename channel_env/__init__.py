"""channel_env: rapid bathymetric channel finding with multiple autonomous surface vehicles.

The public API:

* :class:`Bathymetry` - a depth grid in feet with its placement in the world.
* :func:`scenarios` / :func:`make_scenario` - the built-in maps (``paper-1`` ... ``paper-10``,
  ``charles``, ``test-straight``, ``random`` / ``random:SEED``).
* :func:`load_bathymetry` - arrays, ``.npy``/``.npz``, CSV/XYZ soundings, GeoTIFF/BAG/NetCDF.
* :func:`parallel_env` / :func:`env` - the PettingZoo environment ``channel_search_v0``.
* :mod:`channel_env.onboard` - the vehicle's onboard autonomy (belief, fusion, channel test,
  radio codec), shared by the simulator and the hardware bridge.
"""

from __future__ import annotations

import importlib

from channel_env.bathymetry import MAX_CELLS, Bathymetry, BathymetryError

__version__ = "0.1.0"

_LAZY = {
    "scenarios": ("channel_env.maps", "scenarios"),
    "make_scenario": ("channel_env.maps", "make_scenario"),
    "lawnmower_time_s": ("channel_env.coverage", "lawnmower_time_s"),
    "load_bathymetry": ("channel_env.loaders", "load_bathymetry"),
    "parallel_env": ("channel_env.channel_search", "parallel_env"),
    "env": ("channel_env.channel_search", "env"),
    "raw_env": ("channel_env.channel_search", "raw_env"),
    "ChannelSearchEnv": ("channel_env.channel_search", "ChannelSearchEnv"),
    "default_config": ("channel_env.config", "default_config"),
}

__all__ = ["Bathymetry", "BathymetryError", "MAX_CELLS", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'channel_env' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)

#: Versioned public name, as PettingZoo's own environments (``pursuit_v5``).
channel_search_v0 = importlib.import_module("channel_env.channel_search")
