"""Name registries for the onboard plug-ins (estimators, fusions): one implementation for both.

``Registry(kind, base, entries)``: ``entries`` maps a name to ``"module:Class"``, loaded on first
use. :meth:`Registry.register` adds a name (a ``base`` subclass, or ``"module:Class"``),
:meth:`Registry.names` lists them in registration order (what the config accepts and the contract
tests run over), :meth:`Registry.get` returns the class. A registration made at run time reaches a
benchmark worker process only where that process imports the module that makes it.
"""

from __future__ import annotations

import importlib


class Registry:
    """See the module docstring."""

    def __init__(self, kind: str, base: type, entries: dict[str, str]):
        self.kind, self.base = kind, base
        self.specs: dict[str, str] = {}
        self.classes: dict[str, type] = {}  # registered as objects (need not be importable by name)
        for name, spec in entries.items():
            self.register(name, spec)

    def register(self, name: str, target) -> None:
        """Register ``target`` (a ``base`` subclass, or ``"module:Class"`` loaded on first use) as ``name``."""
        kind, base = self.kind, self.base.__name__
        if not isinstance(name, str) or not name.strip():
            raise ValueError(f"a {kind} name must be a non-empty str, got {name!r}")
        if isinstance(target, str):
            mod, sep, cls = target.partition(":")
            if not sep or not mod or not cls:
                raise ValueError(f"{kind} target {target!r} must be 'module:Class' or a {base} subclass")
            self.specs[name] = target
            self.classes.pop(name, None)
            return
        if not (isinstance(target, type) and issubclass(target, self.base)):
            raise TypeError(f"{kind} target must be a {base} subclass or 'module:Class', got {target!r}")
        self.specs[name] = f"{target.__module__}:{target.__qualname__}"
        self.classes[name] = target

    def names(self) -> list[str]:
        """The registered names, in registration order."""
        return list(self.specs)

    def get(self, name: str) -> type:
        """The class registered as ``name`` (ValueError naming the registered ones when unknown)."""
        if name not in self.specs:
            raise ValueError(f"unknown {self.kind} {name!r}; choose one of {self.names()}")
        if name in self.classes:
            return self.classes[name]
        mod, _, cls = self.specs[name].partition(":")
        return getattr(importlib.import_module(mod), cls)
