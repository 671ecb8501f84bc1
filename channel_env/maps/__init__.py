"""The built-in maps: :func:`scenarios` lists them, :func:`make_scenario` builds one.

Names
-----
``paper-1`` ... ``paper-10``
    The paper's ten simulated fields (:mod:`channel_env.maps.paper`).
``paper-1-aligned``, ``paper-3-aligned``, ``paper-4-aligned``, ``paper-7-aligned``, ``paper-9-aligned``
    Aligned variants (:func:`aligned_scenarios`): the field with its valid straight channels along a grid
    column, so a lawnmower lane runs down them (the lawnmower's lucky case; ``docs/scenarios.md``).
    Accepted by :func:`make_scenario`; not listed by :func:`scenarios`.
``charles``
    A field-like map of the Charles River field area (:mod:`channel_env.maps.charles`).
``test-straight``
    A small map with one straight channel, for fast tests (:mod:`channel_env.maps.small`).
``random``
    A new map drawn from the ``rng`` passed in (:mod:`channel_env.maps.random_maps`); the
    environment draws one per reset from the reset's seed. ``random:SEED`` (``SEED`` an integer) is
    one fixed map: the same on every call.

Arguments of :func:`make_scenario`
----------------------------------
name : str
    One of :func:`scenarios`, or ``random:SEED``.
rng : numpy.random.Generator, optional
    Required for ``random`` (the only source of randomness); ignored by the fixed maps.
tiling : str
    ``"aligned"`` (default: the grid is rotated with the tilted field) or ``"bbox"`` (the authors'
    axis-aligned tiling of the field's bounding box, cells outside NaN); see
    :mod:`channel_env.maps.tilted`. ``"mixed"`` lets the random generator pick (25 % bbox);
    for the fixed maps it means ``"aligned"``.
    ``charles`` and ``test-straight`` are untilted, so both tilings give the same grid.
floor_margin_ft : float, optional
    Deepen every cell deeper than the map's threshold to at least ``threshold + floor_margin_ft``
    (channels keep their cells and shape; banks and flats are unchanged). The paper maps' floors lie
    in 21-26 ft (median ~22.4 ft), so 1 ft changes nothing there and 6 ft makes every channel cell
    26 ft. For studying how an estimator's bias interacts with the channel's depth margin
    (``docs/estimators.md``). The map's name gains ``+margin<M>``.

Fixed maps are cached (a :class:`~channel_env.Bathymetry` is immutable): repeated calls return the
same object. A new built-in map is one call, :func:`register_scenario` ``(name, builder)``.
"""

from __future__ import annotations

import difflib
import functools

import numpy as np

from channel_env.bathymetry import Bathymetry
from channel_env.maps import paper as _paper

__all__ = ["scenarios", "make_scenario", "register_scenario", "is_random", "TILINGS"]

#: Tilings :func:`make_scenario` accepts.
TILINGS = ("aligned", "bbox", "mixed")

#: name -> (builder(tiling) -> Bathymetry, listed by :func:`scenarios`); see :func:`register_scenario`.
_BUILDERS: dict = {}


def register_scenario(name: str, builder, *, listed: bool = True) -> None:
    """Register a built-in map: ``builder(tiling)`` returns its :class:`~channel_env.Bathymetry`
    (``tiling`` ``"aligned"`` or ``"bbox"``; an untilted map may ignore it). ``listed=False``: accepted
    by :func:`make_scenario`, not listed by :func:`scenarios` (the aligned variants). A registered map
    is cached like the others, and the tests that run over :func:`scenarios` cover it."""
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise ValueError(f"a scenario name must be a non-empty str without surrounding spaces, got {name!r}")
    if name == "random" or name.startswith("random:"):
        raise ValueError(f"scenario name {name!r} is reserved for the random generator")
    if not callable(builder):
        raise TypeError(f"scenario builder must be callable(tiling) -> Bathymetry, got {builder!r}")
    _BUILDERS[name] = (builder, bool(listed))
    _fixed.cache_clear()


def _paper_map(number: int, aligned: bool, tiling: str) -> Bathymetry:
    return _paper.paper_scenario(number, tiling, aligned=aligned)


def _charles(tiling: str) -> Bathymetry:
    from channel_env.maps.charles import charles

    return charles()


def _test_straight(tiling: str) -> Bathymetry:
    from channel_env.maps.small import test_straight

    return test_straight()


#: The aligned variants (``paper-K-aligned``): accepted by :func:`make_scenario`, listed apart from
#: :func:`scenarios` (they are not the paper protocol's maps; ``channel-bench --aligned`` adds them).
ALIGNED = _paper.ALIGNED_NAMES


def aligned_scenarios() -> list[str]:
    """Names of the aligned variants ``paper-K-aligned`` (``docs/scenarios.md``)."""
    return list(ALIGNED)


def scenarios() -> list[str]:
    """Names of the built-in scenarios (``random:SEED`` is accepted too, for any integer SEED)."""
    return [*(n for n, (_, listed) in _BUILDERS.items() if listed), "random"]


def is_random(name: str) -> bool:
    """True when ``name`` draws a new map on every call (``random``: it needs an ``rng``)."""
    return str(name).strip() == "random"


def _seed_of(name: str) -> int | None:
    if not name.startswith("random:"):
        return None
    text = name[len("random:"):].strip()
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"scenario {name!r}: SEED in 'random:SEED' must be an integer, got {text!r}") from None


@functools.lru_cache(maxsize=64)
def _fixed(name: str, tiling: str) -> Bathymetry:
    seed = _seed_of(name)
    if seed is not None:
        from channel_env.maps.random_maps import random_bathymetry

        b = random_bathymetry(np.random.default_rng(seed), tiling=tiling)
        return b.replace(name=name)
    return _BUILDERS[name][0]("aligned" if tiling == "mixed" else tiling)


for _name in _paper.NAMES:
    register_scenario(_name, functools.partial(_paper_map, int(_name.split("-")[1]), False))
for _name in ALIGNED:
    register_scenario(_name, functools.partial(_paper_map, int(_name.split("-")[1]), True), listed=False)
register_scenario("charles", _charles)
register_scenario("test-straight", _test_straight)


def make_scenario(name: str, *, rng: np.random.Generator | None = None, tiling: str = "aligned",
                  floor_margin_ft: float | None = None) -> Bathymetry:
    """Build the scenario ``name``; see the module docstring."""
    if floor_margin_ft is not None:
        m = floor_margin_ft
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not np.isfinite(m) or m < 0:
            raise ValueError(f"floor_margin_ft must be a number of feet >= 0, got {floor_margin_ft!r}")
        return with_floor_margin(make_scenario(name, rng=rng, tiling=tiling), float(m))
    if not isinstance(name, str):
        raise TypeError(f"scenario name must be a str, got {type(name).__name__}")
    name = name.strip()
    if tiling not in TILINGS:
        raise ValueError(f"unknown tiling {tiling!r}; expected one of {', '.join(TILINGS)}")
    if is_random(name):
        if rng is None:
            raise ValueError("scenario 'random' draws a new map from a numpy Generator: pass "
                             "rng=np.random.default_rng(seed), or name one fixed map as 'random:SEED'")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        from channel_env.maps.random_maps import random_bathymetry

        return random_bathymetry(rng, tiling=tiling)
    if name in _BUILDERS or _seed_of(name) is not None:
        return _fixed(name, tiling)
    valid = scenarios()
    close = difflib.get_close_matches(name, [*valid, "random:SEED"], n=3, cutoff=0.5)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"unknown scenario {name!r}.{hint} Valid names: {', '.join(valid)}, random:SEED.")


def with_floor_margin(b: Bathymetry, margin_ft: float) -> Bathymetry:
    """``b`` with every cell deeper than its threshold deepened to at least ``threshold + margin_ft``."""
    d = np.array(b.depth_ft, float)
    thr = b.threshold_ft
    deep = np.isfinite(d) & (d > thr)
    d[deep] = np.maximum(d[deep], thr + margin_ft)
    return b.replace(depth_ft=d, name=f"{b.name}+margin{margin_ft:g}",
                     description=(b.description + f" Channel floors deepened to >= {thr + margin_ft:g} ft.").strip())
