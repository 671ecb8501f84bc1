"""Registers ``channel_env/ChannelSearch-v0`` with Gymnasium without importing Gymnasium.

``import channel_env`` must stay cheap (it loads neither Gymnasium nor PettingZoo), yet after it
``gymnasium.make("channel_env/ChannelSearch-v0")`` must work. :func:`install` therefore registers at
once when Gymnasium is already imported, and otherwise puts a one-shot finder on ``sys.meta_path``
that lets Gymnasium import normally and registers right after its module has run. The entry point is
a string, so the env's own modules load only on ``gymnasium.make``.
"""

from __future__ import annotations

import sys

ENV_ID = "channel_env/ChannelSearch-v0"
ENTRY_POINT = "channel_env.single_vehicle:ChannelSearchSingleEnv"


def register() -> None:
    """Register the id with Gymnasium's registry (imports Gymnasium); a no-op when it is there."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


class _Loader:
    """Runs Gymnasium's own loader, then registers."""

    def __init__(self, loader):
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        self._loader.exec_module(module)
        register()

    def __getattr__(self, name):
        return getattr(self._loader, name)


class _Finder:
    """A ``sys.meta_path`` finder that only wraps the loader of the top-level ``gymnasium`` package."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; also keeps the lookup below from recursing
        from importlib.util import find_spec

        spec = find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _Loader(spec.loader)
        return spec


def install() -> None:
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
