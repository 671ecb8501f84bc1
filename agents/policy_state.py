"""Policy state as plain JSON: what a restarted vehicle (the hardware bridge) resumes a policy from.

:meth:`agents.base.VehiclePolicy.state_dict` returns a dict of plain JSON values (no NaN, no
infinity: a log line is strict JSON) and :meth:`~agents.base.VehiclePolicy.load_state_dict` sets a
freshly built policy of the same kind and options back to that state. Nothing is unpickled and no
class is named by the data: :func:`decode` builds only lists, tuples, sets, dicts, floats and numpy
arrays of a few numeric dtypes, and each policy restores its own attributes by name, so a state read
from a file cannot run code.

* :func:`encode` / :func:`decode` - tuples, sets, dicts with non-string keys, infinities and NaN,
  numpy scalars and arrays, as tagged JSON (``{"~t": [...]}``, ``{"~s": [...]}``, ``{"~d": [[k, v],
  ...]}``, ``{"~f": "inf"}``, ``{"~a": [...], "dtype": "int64", "shape": [...]}``).
* :func:`rng_state` / :func:`set_rng_state` - a ``np.random.Generator``'s bit-generator state.
* :func:`follower_state` / :func:`follower_from` - an :class:`agents.channel_paths.Follower` (its
  planner is the policy's own, rebuilt with the policy).
"""

from __future__ import annotations

import math

import numpy as np

DTYPES = ("bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64", "float32", "float64")


class PolicyStateError(ValueError):
    """A policy state that does not fit the policy it is loaded into; the message says why."""


def encode(x):
    """``x`` as plain JSON values (see the module docstring)."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, (int, np.integer)) and not isinstance(x, np.bool_):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        f = float(x)
        return f if math.isfinite(f) else {"~f": repr(f)}
    if isinstance(x, np.ndarray):
        if x.dtype.name not in DTYPES:
            raise PolicyStateError(f"cannot encode an array of dtype {x.dtype}")
        return {"~a": [encode(v) for v in x.ravel().tolist()], "dtype": x.dtype.name, "shape": list(x.shape)}
    if isinstance(x, tuple):
        return {"~t": [encode(v) for v in x]}
    if isinstance(x, (set, frozenset)):
        return {"~s": [encode(v) for v in sorted(x, key=repr)]}
    if isinstance(x, list):
        return [encode(v) for v in x]
    if isinstance(x, dict):
        if all(isinstance(k, str) and not k.startswith("~") for k in x):
            return {k: encode(v) for k, v in x.items()}
        return {"~d": [[encode(k), encode(v)] for k, v in x.items()]}
    raise PolicyStateError(f"cannot encode a {type(x).__name__} as policy state")


def decode(x):
    """The inverse of :func:`encode`."""
    if isinstance(x, list):
        return [decode(v) for v in x]
    if not isinstance(x, dict):
        return x
    if "~t" in x:
        return tuple(decode(v) for v in x["~t"])
    if "~s" in x:
        return {decode(v) for v in x["~s"]}
    if "~d" in x:
        return {decode(k): decode(v) for k, v in x["~d"]}
    if "~f" in x:
        if x["~f"] not in ("inf", "-inf", "nan"):
            raise PolicyStateError(f"not a special float: {x['~f']!r}")
        return float(x["~f"])
    if "~a" in x:
        if x.get("dtype") not in DTYPES:
            raise PolicyStateError(f"array dtype must be one of {DTYPES}, got {x.get('dtype')!r}")
        return np.array([decode(v) for v in x["~a"]], dtype=x["dtype"]).reshape(x["shape"])
    return {k: decode(v) for k, v in x.items()}


def rng_state(rng: np.random.Generator) -> dict:
    """The generator's bit-generator state (plain ints and strings)."""
    return encode(rng.bit_generator.state)


def set_rng_state(rng: np.random.Generator, state: dict) -> None:
    s = decode(state)
    if not isinstance(s, dict) or s.get("bit_generator") != type(rng.bit_generator).__name__:
        raise PolicyStateError(f"rng state is for {s.get('bit_generator') if isinstance(s, dict) else s!r}, "
                               f"the policy's generator is {type(rng.bit_generator).__name__}")
    rng.bit_generator.state = s


def follower_state(f) -> dict | None:
    """An :class:`~agents.channel_paths.Follower` as plain values (None stays None)."""
    if f is None:
        return None
    return encode({"legs": [list(map(tuple, leg)) for leg in f.legs], "kind": f.kind, "lookahead": f.lookahead,
                   "revisit": f.revisit, "dropped": list(f.dropped)})


def follower_from(state, planner):
    """The Follower of :func:`follower_state`, on ``planner``."""
    if state is None:
        return None
    from agents.channel_paths import Follower

    s = decode(state)
    f = Follower(planner, [], s["kind"], lookahead=s["lookahead"], revisit=s["revisit"])
    f.legs = [[tuple(int(v) for v in c) for c in leg] for leg in s["legs"]]
    f.dropped = list(s["dropped"])
    return f


def get_attrs(obj, names) -> dict:
    """``{name: encode(obj.name)}`` for each name."""
    return {n: encode(getattr(obj, n)) for n in names}


def set_attrs(obj, names, state: dict, what: str) -> None:
    """Set each of ``names`` on ``obj`` from ``state`` (all must be there, nothing else)."""
    missing, extra = set(names) - set(state), set(state) - set(names)
    if missing or extra:
        raise PolicyStateError(f"{what} state: missing {sorted(missing)}, unknown {sorted(extra)}")
    for n in names:
        setattr(obj, n, decode(state[n]))
