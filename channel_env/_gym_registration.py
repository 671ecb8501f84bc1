"""Registers ``channel_env/ChannelSearch-v0`` with Gymnasium without importing Gymnasium.

``import channel_env`` must stay cheap (it loads neither Gymnasium nor PettingZoo), yet after it
``gymnasium.make("channel_env/ChannelSearch-v0")`` must work, whatever else was imported in between.
:func:`install` therefore registers at once when Gymnasium is already imported, and otherwise puts a
finder on ``sys.meta_path`` that wraps the loader of the top-level ``gymnasium`` package: Gymnasium
imports normally and the id is registered right after its module has run. The finder stays until
then: a lookup that does not import (``importlib.util.find_spec("gymnasium")``, as TorchRL, SB3 and
SuperSuit probe for optional libraries) leaves it in place. The entry point is a string, so the
env's own modules load only on ``gymnasium.make``.
"""

from __future__ import annotations

import sys
import threading

ENV_ID = "channel_env/ChannelSearch-v0"
ENTRY_POINT = "channel_env.single_vehicle:ChannelSearchSingleEnv"


def register() -> None:
    """Register the id with Gymnasium's registry (imports Gymnasium); a no-op when it is there."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT)


class _Loader:
    """Runs Gymnasium's own loader, then registers and takes the finder off ``sys.meta_path``."""

    def __init__(self, loader):
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        self._loader.exec_module(module)
        _uninstall()
        register()

    def __getattr__(self, name):
        return getattr(self._loader, name)


class _Finder:
    """A ``sys.meta_path`` finder that only wraps the loader of the top-level ``gymnasium`` package.

    It answers every lookup of ``gymnasium`` (a probe as well as an import) until the package has run."""

    def __init__(self):
        self._busy = threading.local()  # set while this thread asks the other finders

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium" or getattr(self._busy, "on", False):
            return None
        from importlib.util import find_spec

        self._busy.on = True
        try:
            spec = find_spec(name)
        finally:
            self._busy.on = False
        if spec is not None and spec.loader is not None and not isinstance(spec.loader, _Loader):
            spec.loader = _Loader(spec.loader)
        return spec


def _uninstall() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _Finder)]


def install() -> None:
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
