"""The benchmark's run lists and seeds: :func:`build_runs`, :func:`run_seed`, :func:`parse_env_options`.

Protocols
---------
``paper``
    The paper's 640 Monte Carlo runs: scenarios ``paper-1`` ... ``paper-10`` x 1-4 vehicles x
    (1 lawnmower run + 5 runs each of PBACS, UCB and MVI), the full time limit.
``quick``
    :data:`QUICK_SCENARIOS` (``paper-1``, a straight channel, and ``paper-6``, the very curved one)
    x vehicles 1 and 3 x 1 run of each of lawnmower, PBACS, UCB and MVI = 16 runs, the full time
    limit, with ``estimator=exact_gp`` unless ``--env estimator=...`` overrides it
    (:data:`PROTOCOL_ENV`); its wall time, with the command and the day it was measured: the README's
    Figures table (the one place for it). With the authors' literal Fast GPR
    (``--env estimator=fast_gpr``) the same 16 runs take about 20 minutes and time out.

``--scenarios``, ``--policies``, ``--vehicles`` and ``--runs`` replace the protocol's lists; with
``--runs R`` every policy gets ``R`` runs, otherwise a policy keeps the protocol's count (a policy the
protocol does not name gets 5 runs under ``paper`` and 1 under ``quick``).

Seeds
-----
Run ``run`` (0-based) of ``(scenario, vehicles)`` has the seed
``np.random.SeedSequence([seed, zlib.crc32(scenario.encode()), vehicles, run]).generate_state(1)[0]``:
the same for every policy (paired comparisons), independent of run order and of the worker (Python's
``hash()`` differs between processes, ``zlib.crc32`` does not). The runs differ in sensor noise and
stochastic choices; ``scenario="random"`` also draws its map from the seed.

Env options
-----------
``--env key=value`` values are parsed as ``None`` (``none``/``null``), booleans (``true``/``false``),
integers, floats, JSON objects or lists (``{...}``/``[...]``), else strings; they are checked by the
env's own :func:`channel_env.config.make_config` (an unknown key or bad value is its error).
``scenario`` and ``n_vehicles`` come from the run list and cannot be set there.

Settings
--------
``--settings default`` (the default) runs every policy with the env's defaults and its own option
defaults. ``--faithful`` (= ``--settings faithful``) runs the paper-faithful settings of
:data:`SETTINGS` (``docs/faithful.md`` says why each): the lawnmower and PBACS on waypoint moves
(``move_model="waypoint"``, as the Herons drove them), PBACS in Algorithm 1's path-following form
(``follow="paper"``), UCB and MVI with heading-constrained moves (the MDP's own model). Common to
both (the defaults): the estimator-balanced MDP variance scale and the symmetric A* tie-break. A
``--env`` value applies to every policy and wins over the settings.

``--option POLICY.KEY=VALUE`` sets one policy option (repeatable), over the settings', e.g.
``--faithful --option pbacs.follow=extended``: PBACS on waypoint moves with its additions.

``--aligned`` adds the aligned variant ``paper-K-aligned`` of each ``paper-K`` scenario of the run
list that has one (:func:`with_aligned`; paper-1, 3, 4, 7 and 9): the lawnmower's lucky case, one lane down a channel.
"""

from __future__ import annotations

import dataclasses
import json
import re
import zlib

import numpy as np

PAPER_SCENARIOS = tuple(f"paper-{i}" for i in range(1, 11))
QUICK_SCENARIOS = ("paper-1", "paper-6")
METHODS = ("lawnmower", "ucb", "mvi", "pbacs")

#: protocol -> (scenarios, vehicles, {policy: runs}, runs for a policy it does not name)
PROTOCOLS = {
    "paper": (PAPER_SCENARIOS, (1, 2, 3, 4), {"lawnmower": 1, "pbacs": 5, "ucb": 5, "mvi": 5}, 5),
    "quick": (QUICK_SCENARIOS, (1, 3), {"lawnmower": 1, "pbacs": 1, "ucb": 1, "mvi": 1}, 1),
}

#: Env options a protocol sets unless ``--env`` overrides them. ``quick`` runs the exact GP (the authors'
#: kernel and noise): with the authors' literal Fast GPR (the env default) a quick run takes ~20 min
#: here and, on these maps, its mean-of-means belief finds no channel (see channel_env's fast_gpr docs).
PROTOCOL_ENV = {"paper": {}, "quick": {}}

QUICK_HELP = ("quick = scenarios paper-1 and paper-6 x vehicles 1 and 3 x 1 run each of lawnmower, pbacs, "
              "ucb and mvi = 16 runs at the full time limit (max_time_s), with estimator=exact_gp unless "
              "--env estimator=... says otherwise (wall time: the README's Figures table)")

_RESERVED_ENV = ("scenario", "n_vehicles")

#: settings -> policy -> (env overrides, policy options); a policy not named runs with the defaults.
SETTINGS = {
    "default": {},
    "faithful": {
        "lawnmower": ({"move_model": "waypoint"}, {}),
        "pbacs": ({"move_model": "waypoint"}, {"follow": "paper"}),
        "ucb": ({"move_model": "heading"}, {}),
        "mvi": ({"move_model": "heading"}, {}),
    },
}


def policy_settings(settings: str, policy: str, env: dict | None = None,
                    options: dict | None = None) -> tuple[dict, dict]:
    """``(env, options)`` of ``policy`` under ``settings``: the settings' env overrides under ``env``
    (the run's ``--env`` values win), and the policy's options under ``options[policy]`` (the run's
    ``--option`` values win)."""
    if settings not in SETTINGS:
        raise ValueError(f"unknown settings {settings!r}; choose one of {sorted(SETTINGS)}")
    over, opts = SETTINGS[settings].get(policy, ({}, {}))
    return {**over, **(env or {})}, {**opts, **((options or {}).get(policy) or {})}


def parse_policy_options(items) -> dict:
    """``["pbacs.follow=paper", ...]`` -> ``{"pbacs": {"follow": "paper"}}`` (values as :func:`parse_value`).
    The key is after the *last* dot, so a learned policy's path may hold dots:
    ``maskable_ppo:baselines/models/maskable_ppo_channel.zip.temperature=0.5``."""
    out: dict = {}
    for item in items or ():
        lhs, sep, value = str(item).partition("=")
        pol, dot, key = lhs.strip().rpartition(".")
        if not sep or not dot or not pol or not key:
            raise ValueError(f"--option expects POLICY.KEY=VALUE (e.g. pbacs.follow=paper), got {item!r}")
        out.setdefault(pol, {})[key] = parse_value(value)
    return out


def check_policy_options(options: dict, policies) -> str | None:
    """None, or the error of ``--option`` values (:func:`parse_policy_options`) naming a policy not in
    ``policies``. (Whether the policy takes them is checked by building it:
    :func:`baselines.execute.check_options`.)"""
    for pol in options:
        if pol not in policies:
            return f"--option names policy {pol!r}, which this run does not run; its policies: {', '.join(policies)}"
    return None


def with_aligned(scenarios) -> list[str]:
    """``scenarios`` with ``paper-K-aligned`` after each ``paper-K`` that has one (others unchanged)."""
    from channel_env.maps import aligned_scenarios

    aligned_names = set(aligned_scenarios())
    out = []
    for s in scenarios:
        out.append(s)
        if f"{s}-aligned" in aligned_names:
            out.append(f"{s}-aligned")
    return list(dict.fromkeys(out))


@dataclasses.dataclass(frozen=True, order=True)
class RunSpec:
    """One Monte Carlo run; ``key`` identifies it in ``results.csv``."""

    scenario: str
    policy: str
    vehicles: int
    run: int
    seed: int

    @property
    def key(self) -> tuple[str, str, int, int]:
        return (self.scenario, self.policy, self.vehicles, self.run)


def run_seed(seed: int, scenario: str, vehicles: int, run: int) -> int:
    """The run's seed (see the module docstring); a Python int below 2**32."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(str(scenario).encode()), int(vehicles), int(run)])
    return int(ss.generate_state(1)[0])


def build_runs(protocol: str = "paper", *, scenarios=None, policies=None, vehicles=None, runs=None,
               seed: int = 0) -> list[RunSpec]:
    """The run list of ``protocol`` with any of its lists replaced; ordered scenario, vehicles, policy, run."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose one of {sorted(PROTOCOLS)}")
    p_scen, p_veh, p_counts, other = PROTOCOLS[protocol]
    scenarios = list(dict.fromkeys(scenarios or p_scen))
    vehicles = list(dict.fromkeys(int(v) for v in (vehicles or p_veh)))
    policies = list(dict.fromkeys(policies or p_counts))
    if runs is not None and int(runs) < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    out = []
    for s in scenarios:
        for n in vehicles:
            for pol in policies:
                count = int(runs) if runs is not None else p_counts.get(pol, other)
                out.extend(RunSpec(s, pol, n, r, run_seed(seed, s, n, r)) for r in range(count))
    return out


_INT = re.compile(r"[+-]?\d+")


def parse_value(text: str):
    """``"None"`` -> None, ``"true"`` -> True, ``"3"`` -> 3, ``"2.5"`` -> 2.5, ``"{...}"`` -> dict, else str."""
    t = text.strip()
    low = t.lower()
    if low in ("none", "null"):
        return None
    if low in ("true", "false"):
        return low == "true"
    if _INT.fullmatch(t):
        return int(t)
    try:
        return float(t)
    except ValueError:
        pass
    if t[:1] in "{[":
        try:
            return json.loads(t)
        except json.JSONDecodeError as e:
            raise ValueError(f"value {text!r} looks like JSON but does not parse: {e}") from None
    return t


def parse_env_options(items) -> dict:
    """``["key=value", ...]`` -> a dict of typed env options, checked by the env's config.

    Raises ``ValueError`` with the env's own message for an unknown key or a bad value.
    """
    from channel_env.config import make_config

    out = {}
    for item in items or ():
        key, sep, value = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--env expects key=value, got {item!r}")
        if key in _RESERVED_ENV:
            raise ValueError(f"--env {key}=... is set by the run list; use --scenarios / --vehicles instead")
        out[key] = parse_value(value)
    make_config(out)  # the env's own validation (unknown keys, types, ranges)
    return out
