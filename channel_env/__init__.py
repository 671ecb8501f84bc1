"""channel_env: rapid bathymetric channel finding with multiple autonomous surface vehicles.

The public API:

* :class:`Bathymetry` - a depth grid in feet with its placement in the world.
* :func:`scenarios` / :func:`make_scenario` - the built-in maps (``paper-1`` ... ``paper-10``,
  ``charles``, ``test-straight``, ``random`` / ``random:SEED``).
* :func:`load_bathymetry` - arrays, ``.npy``/``.npz``, CSV/XYZ soundings, GeoTIFF/BAG/NetCDF.
* :func:`parallel_env` / :func:`env` - the PettingZoo environment ``channel_search_v1`` (``observation="v0"``:
  the observation layout of ``channel_search_v0``).
* :mod:`channel_env.onboard` - the vehicle's onboard autonomy (belief, fusion, channel test,
  radio codec), written to run unchanged behind a hardware bridge.

Importing the package is cheap: everything but :class:`Bathymetry` loads on first use, so
``import channel_env.onboard`` / ``channel_env.maps`` / ``channel_env.loaders`` load neither
PettingZoo, Gymnasium, the simulator nor matplotlib (``tests/test_imports.py``).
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
#: Submodules reached as attributes without an import statement (loaded on first use).
_LAZY_MODULES = {
    # Versioned public name, as PettingZoo's own environments (``pursuit_v5``).
    "channel_search_v1": "channel_env.channel_search",
    # the same module: ``channel_search_v0``'s observation layout is ``observation="v0"``
    "channel_search_v0": "channel_env.channel_search",
}

__all__ = ["Bathymetry", "BathymetryError", "MAX_CELLS", *_LAZY, *_LAZY_MODULES]


def __getattr__(name):
    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    if name in _LAZY_MODULES:
        value = importlib.import_module(_LAZY_MODULES[name])
        globals()[name] = value
        return value
    raise AttributeError(f"module 'channel_env' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)

# gymnasium.make("channel_env/ChannelSearch-v0") after `import channel_env`, with no Gymnasium import here.
importlib.import_module("channel_env._gym_registration").install()
