"""Typed settings: one key's type, default, bounds and meaning, and the one check of its values.

A :class:`Setting` is the single source of a configuration key: the env config
(:mod:`channel_env.config`), the onboard autonomy's (:mod:`channel_env.onboard.config`), ``channel-train``'s
(:mod:`baselines.rl.training`) and the bridge's mission file (:mod:`bridge.mission_file`) each declare
their keys as a tuple of settings, and take their defaults, their checks, their error messages and
their documentation tables from them. Imports nothing but the standard library (it is part of the
onboard code).

Kinds: ``"float"`` (a finite real number, not a bool; stored as ``float``), ``"int"`` (an integral
number; stored as ``int``), ``"bool"``, ``"str"`` (a non-empty string), ``"choice"`` (one of
``choices``), ``"dict"`` (a table of options) and ``"any"`` (checked elsewhere: maps, fault
schedules, per-vehicle lists). ``none_ok``: ``None`` is allowed (with the meaning ``doc`` gives).
Bounds: ``lo`` / ``hi`` inclusive unless ``lo_open`` / ``hi_open``.

:meth:`Setting.check` returns the normalised value or raises ``ValueError`` with ``"must be ...,
got ..."``; callers prefix the key's name as their users write it (``config 'window'``,
``onboard.window:``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
from typing import Any

KINDS = ("float", "int", "bool", "str", "choice", "dict", "any")


@dataclasses.dataclass(frozen=True)
class Setting:
    """One configuration key (see the module docstring)."""

    name: str
    default: Any
    doc: str
    kind: str = "float"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    none_ok: bool = False
    choices: tuple = ()
    odd: bool = False
    what: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"setting {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")

    def fresh_default(self):
        """A copy of the default (a dict default is never shared)."""
        return copy.deepcopy(self.default)

    def bounds_text(self) -> str:
        """``"> 0 and <= 16"``, or ``""`` without bounds."""
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        return " and ".join(parts)

    def describe(self) -> str:
        """What a valid value is, in words (the docs' type column and the errors)."""
        if self.what:
            return self.what
        if self.kind == "choice":
            s = " or ".join(repr(c) for c in self.choices)
        elif self.kind in ("float", "int"):
            s = "a finite number" if self.kind == "float" else "an integer"
            b = self.bounds_text()
            s += f" {b}" if b else ""
            if self.odd:
                s = "an odd " + s[3:]
        else:
            s = {"bool": "true or false", "str": "a non-empty string", "dict": "a table (dict) of options",
                 "any": "see its description"}[self.kind]
        return s + (" or None" if self.none_ok else "")

    def _fail(self, v, what: str | None = None):
        raise ValueError(f"must be {what or self.describe()}, got {v!r}")

    def check(self, v):
        """The normalised value; ``ValueError("must be ..., got ...")`` for a bad one."""
        if v is None and self.none_ok:
            return None
        k = self.kind
        if k == "any":
            return v
        if k == "bool":
            if not isinstance(v, bool) and type(v).__name__ not in ("bool_", "bool"):  # numpy 1 / numpy 2
                self._fail(v)
            return bool(v)
        if k == "str":
            if not isinstance(v, str) or not v.strip():
                self._fail(v)
            return v
        if k == "choice":
            if not isinstance(v, str) or v not in self.choices:
                self._fail(v, "one of " + ", ".join(repr(c) for c in self.choices)
                           + (" or None" if self.none_ok else ""))
            return v
        if k == "dict":
            if not isinstance(v, dict):
                raise ValueError(f"must be {self.describe()}, got {type(v).__name__}")
            return v
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            self._fail(v)
        f = float(v)
        if k == "int" and f != int(f):
            self._fail(v)
        if self.lo is not None and (f <= self.lo if self.lo_open else f < self.lo):
            self._fail(v, self.bounds_text())
        if self.hi is not None and (f >= self.hi if self.hi_open else f > self.hi):
            self._fail(v, self.bounds_text())
        if self.odd and int(f) % 2 == 0:
            self._fail(v, "odd")
        return int(f) if k == "int" else f


def by_name(settings) -> dict[str, Setting]:
    """``{name: setting}`` of a tuple of settings."""
    return {s.name: s for s in settings}


def defaults(settings) -> dict:
    """``{name: default}`` (fresh copies) of a tuple of settings."""
    return {s.name: s.fresh_default() for s in settings}


def unknown_keys(given, settings) -> list[str]:
    """``"'kye' (did you mean 'key'?)"`` for each key of ``given`` no setting declares, sorted."""
    import difflib

    names = [s.name for s in settings]
    out = []
    for k in sorted(set(given) - set(names), key=str):
        h = difflib.get_close_matches(str(k), names, n=1)
        out.append(f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else ""))
    return out


def markdown_table(settings) -> str:
    """The docs table ``| key | default | values | meaning |`` of a tuple of settings (one row each)."""
    rows = ["| key | default | values | meaning |", "|---|---|---|---|"]
    rows += [f"| ``{s.name}`` | {format_default(s)} | {s.describe()} | {s.doc} |" for s in settings]
    return "\n".join(rows)


def format_default(s: Setting) -> str:
    """A default as the docs tables write it: strings and containers in double backquotes."""
    d = s.default
    if isinstance(d, str):
        return f'``"{d}"``'
    if isinstance(d, (dict, tuple, list)):
        return f"``{d!r}``"
    if isinstance(d, float) and d == int(d) and abs(d) < 1e15:
        return f"{d:.1f}"
    return repr(d) if not isinstance(d, bool) else str(d)
