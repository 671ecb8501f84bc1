"""Physical limits of a mission: ``bound_s`` (no team finishes earlier) and ``oracle_s`` (a team that
knows the truth finishes by then), the ``results.csv`` columns of the same names.

Both are computed from a mission's map, its threshold, the vehicles' start poses and move tables
(the env's heading-constrained moves, or waypoint moves, one table per vehicle) and the map-epoch
schedule of its fusion (the channel test runs only when a map epoch is published:
:mod:`channel_env.onboard.autonomy`). Routes are lengths in cells of the one route search,
:class:`channel_env.routes.RouteGraph`; one straight cell takes ``cell_size_m / speed_mps`` seconds.

``bound_s`` = the first map epoch at or after ``max(L / (N v), D / v)``:

* ``L``: the length (m) of the shortest true channel (``Bathymetry.true_channel``); the team must
  sound every cell of some true channel (``channel_sounded``) and together drive at least ``L``
  (the old ``lower_bound_s`` = ``L / (N v)``, kept as its own column);
* ``D``: the shortest route (m) from any vehicle's start pose until it *enters* a goal-edge cell of a
  true channel (a deep goal-edge cell 8-connected through deep cells to a deep start-edge cell): the
  route to the cell's centre less half of its last step, since a reading is taken as soon as the
  vehicle is over the cell (less 4 sd of ``nav_jitter_std_m`` more, which may attribute a reading to a
  cell ahead). Some vehicle must sound such a cell before any channel test can pass;
* the epoch: ``mdkc`` publishes at ``k P + (n_it - 1) g`` (round period ``P`` = 40 s, ``n_it``
  iterations ``g`` = 3 s apart, ``k >= 1``); where a teammate can be lost (faults or imperfect links
  configured, or a range below the map's diagonal; ``adapt_iterations``) a round may publish after as
  few as one iteration, so every
  ``k P + j g``, ``0 <= j < n_it``, counts. ``share_soundings`` publishes at ``k * map_period_s``.

``oracle_s``: a feasible plan of a team that knows the truth. The shortest true channel's cells
``p_0 .. p_{K-1}`` are split into contiguous pieces, one per vehicle (a vehicle may get none); each
vehicle drives from its start pose through its piece's cells in order, on the least route between
consecutive cells (min-plus over the 8 headings at each cell; routes between consecutive cells searched
within :data:`TRANSFER_LIMIT_CELLS`); the best split and assignment of pieces to vehicles (an exact search over subsets of
vehicles, for up to :data:`MAX_ORACLE_VEHICLES` vehicles; a larger team uses the ones nearest the
channel's first cell) minimizes the time ``T`` at which the last cell is reached. ``oracle_s`` is the
publish time of the first map epoch whose data includes every reading taken before ``T``: ``mdkc``,
the round starting at or after ``T`` (a round's estimate is taken at its start); ``share_soundings``,
the first map time after the first share at or after ``T``; plus ``latency_s``. It assumes the links
deliver (it is computed for perfect links) and that a sounded deep cell then passes the channel
test: ``tests/test_bounds.py`` drives the plan in the env (:func:`oracle_plan` gives its actions) and
checks the env's channel test passes by ``oracle_s``.

:func:`mission_bounds` computes both for a reset mission; :func:`fill_rows` fills rows without them
(``results.csv`` files written before these columns) for the report, from each row's scenario,
vehicles, seed and the folder's ``config.json``.
"""

from __future__ import annotations

import json
import math

import numpy as np

#: Largest team the oracle's exact split search covers (2^N subsets); larger teams use this many.
MAX_ORACLE_VEHICLES = 6
_EPS = 1e-9
#: Search radius (cells) of a route between consecutive channel cells; a longer one (a state whose every
#: route to the next cell is longer) is searched in full. Leaving out a longer route can only raise
#: ``oracle_s``, which stays feasible (an upper bound).
TRANSFER_LIMIT_CELLS = 24.0


# --------------------------------------------------------------------------- epochs
def _epoch_params(mission) -> dict | None:
    """The map-epoch schedule of the mission's fusion (the same for every vehicle), or None for a fusion
    this module does not know."""
    fusion = mission.onboard[0].fusion
    cfg = mission.cfg
    latency = float(cfg.get("latency_s", 0.0) or 0.0)
    if hasattr(fusion, "round_period_s"):  # mdkc
        n_it = int(fusion.n_iterations) if mission.n > 1 else 1
        lossy = mission.n > 1 and bool(getattr(fusion, "adapt_iterations", False)) and _links_may_fail(mission)
        return {"kind": "mdkc", "period": fusion.round_period_s, "gap": fusion.iteration_gap_s,
                "n_it": n_it, "j_min": 0 if lossy else n_it - 1, "latency": latency}
    if hasattr(fusion, "map_period_s"):  # share_soundings
        share = float(getattr(fusion, "share_period_s", fusion.map_period_s))
        return {"kind": "share", "period": float(fusion.map_period_s), "share": share, "n": mission.n,
                "latency": latency}
    return None


def _links_may_fail(mission) -> bool:
    """A teammate may go unheard: a fault or an imperfect link configured, or a range below the map's
    diagonal."""
    cfg, b = mission.cfg, mission.bathy
    diag = math.hypot(*b.shape) * b.cell_size_m
    return bool(cfg.get("vehicle_failures") or cfg.get("failure_rate_per_h") or cfg.get("link_blackouts")
                or cfg.get("comms_range_schedule") or cfg.get("drop_prob") or cfg.get("max_message_bytes")
                or float(cfg.get("comms_range_m", math.inf)) < diag)


def _ceil_k(t: float, period: float) -> int:
    return max(1, math.ceil(t / period - _EPS))


def first_epoch_at_or_after(t: float, ep: dict) -> float:
    """The earliest time >= ``t`` at which a channel test can run (``bound_s``'s rounding)."""
    p = ep["period"]
    if ep["kind"] == "share":
        return _ceil_k(t, p) * p
    k = max(1, math.floor(t / p))
    best = math.inf
    for kk in (k, k + 1):
        for j in range(ep["j_min"], ep["n_it"]):
            e = kk * p + j * ep["gap"]
            if e >= t - _EPS:
                best = min(best, e)
    return best


def epoch_with_data_of(t: float, ep: dict) -> float:
    """Publish time of the first epoch whose map holds every reading taken before ``t`` (``oracle_s``)."""
    p, lat = ep["period"], ep["latency"]
    if ep["kind"] == "share":
        if ep["n"] > 1:
            s = ep["share"]
            t = _ceil_k(t, s) * s + lat
        return _ceil_k(t, p) * p
    k = _ceil_k(t, p)
    return k * p + (ep["n_it"] - 1) * ep["gap"] + (lat if ep["n_it"] > 1 else 0.0)


# --------------------------------------------------------------------------- routes
def _poses(mission, poses):
    """``poses``, or the vehicles' poses now (at reset: their start poses)."""
    if poses is None:
        return [(int(r), int(c), int(h)) for r, c, h in zip(mission.r, mission.c, mission.h)]
    return [tuple(int(v) for v in p) for p in poses]


def _graphs(mission):
    from channel_env.routes import RouteGraph

    return [RouteGraph.for_moves(t) for t in mission.vehicle_moves]


def _start_states(mission, graphs, poses):
    return [g.state(*p) for g, p in zip(graphs, poses)]


def channel_goal_cells(bathy, threshold_ft) -> np.ndarray:
    """``(rows, cols)`` bool: goal-edge cells of some true channel (8-connected deep cells to a deep
    start-edge cell)."""
    from scipy import ndimage

    deep = bathy.deep_mask(threshold_ft)
    labels, n = ndimage.label(deep, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return np.zeros(deep.shape, dtype=bool)
    ok = np.unique(labels[bathy.start_mask & deep])
    ok = ok[ok > 0]
    return np.isin(labels, ok) & bathy.goal_mask & deep


def goal_entry_cells(mission, poses=None) -> float:
    """``D`` in cells: the least route from a start pose until entering a goal-edge cell of a true
    channel (inf when there is none)."""
    from channel_env.grid import HEADING_STEP

    poses = _poses(mission, poses)
    goal = channel_goal_cells(mission.bathy, mission.threshold_ft)
    cells = np.argwhere(goal)
    if cells.size == 0:
        return math.inf
    graphs = _graphs(mission)
    best = math.inf
    for g, p in zip(graphs, poses):
        if goal[p[0], p[1]]:
            return 0.0
        states = np.concatenate([g.cell_states(c) for c in cells])
        d = g.distances_from([g.state(*p)])[0][states]
        entry = d - 0.5 * HEADING_STEP[states % 8]
        best = min(best, float(np.min(entry)))
    # navigation jitter attributes a reading up to a few sd away: 4 sd earlier (a 3e-5 tail per axis)
    jitter = float(mission.cfg.get("nav_jitter_std_m", 0.0) or 0.0)
    return max(best - 4.0 * jitter / mission.bathy.cell_size_m, 0.0)


def _transfer(graph, path) -> np.ndarray:
    """``(K-1, 8, 8)``: least route lengths from each heading state of ``path[j]`` to each of ``path[j+1]``."""
    out = np.empty((max(len(path) - 1, 0), 8, 8))
    for j in range(len(path) - 1):
        src = graph.cell_states(path[j])
        d = graph.distances_from(src, limit=TRANSFER_LIMIT_CELLS)[:, graph.cell_states(path[j + 1])]
        far = ~np.isfinite(d).any(axis=1)
        if far.any():  # a state that needs a longer detour: search it without the limit
            d[far] = graph.distances_from(src[far])[:, graph.cell_states(path[j + 1])]
        out[j] = d
    return out


def _piece_costs(graph, start: int, path, transfer) -> np.ndarray:
    """``C[a, b]`` (cells): from ``start`` through ``path[a] .. path[b]`` in order; inf below the diagonal."""
    k = len(path)
    dist = graph.distances_from([start])[0]
    v = np.stack([dist[graph.cell_states(c)] for c in path])  # (K, 8): arrival at path[a]
    first_move = float(np.min(np.where(graph.child[start] >= 0, graph.step[start], np.inf)))
    c = np.full((k, k), np.inf)
    c[np.arange(k), np.arange(k)] = v.min(axis=1)
    for j in range(k - 1):
        v[:j + 1] = np.min(v[:j + 1, :, None] + transfer[j][None], axis=1)
        c[:j + 1, j + 1] = v[:j + 1].min(axis=1)
    return np.maximum(c, first_move)  # a vehicle sounds even its start cell only once it moves


def _best_split(costs: list[np.ndarray]) -> tuple[float, list[tuple[int, int, int]]]:
    """Least max piece time over splits of ``0..K-1`` into contiguous pieces, each to a distinct vehicle:
    ``(time, [(vehicle, a, b), ...])`` in path order."""
    n, k = len(costs), costs[0].shape[0]
    # ext[i][a, b'] = cost of vehicle i covering a .. b'-1 (b' > a)
    ext = []
    for c in costs:
        e = np.full((k + 1, k + 1), np.inf)
        e[:k, 1:] = c
        ext.append(e)
    f = {0: np.full(k + 1, np.inf)}
    f[0][0] = 0.0
    arg = {}
    for size in range(n):
        for s in [m for m in list(f) if bin(m).count("1") == size]:
            for i in range(n):
                if s >> i & 1:
                    continue
                cand = np.maximum(f[s][:, None], ext[i])  # (from, to)
                frm = np.argmin(cand, axis=0)
                val = cand[frm, np.arange(k + 1)]
                s2 = s | 1 << i
                cur = f.setdefault(s2, np.full(k + 1, np.inf))
                for to in np.flatnonzero(val < cur - 1e-12):
                    cur[to] = val[to]
                    arg[(s2, int(to))] = (s, i, int(frm[to]))
    best_s = min(f, key=lambda m: f[m][k])
    t = float(f[best_s][k])
    pieces, s, to = [], best_s, k
    while to > 0 and math.isfinite(t):
        s0, i, frm = arg[(s, to)]
        pieces.append((i, frm, to - 1))
        s, to = s0, frm
    return t, pieces[::-1]


def _oracle_split(mission, poses=None):
    poses = _poses(mission, poses)
    path = mission.bathy.true_channel(mission.threshold_ft)
    if path is None:
        return None
    graphs = _graphs(mission)
    starts = _start_states(mission, graphs, poses)
    transfers = {}
    for g in graphs:
        if id(g) not in transfers:
            transfers[id(g)] = _transfer(g, path)
    costs = [_piece_costs(g, s, path, transfers[id(g)]) for g, s in zip(graphs, starts)]
    team = list(range(len(costs)))
    if len(team) > MAX_ORACLE_VEHICLES:
        team = sorted(team, key=lambda i: float(costs[i][0].min()))[:MAX_ORACLE_VEHICLES]
    t, pieces = _best_split([costs[i] for i in team])
    return t, [(team[i], a, b) for i, a, b in pieces], path, graphs, starts, transfers


def oracle_plan(mission, poses=None) -> dict:
    """The oracle's plan: ``{"time_cells", "pieces": [(vehicle, a, b)], "actions": {vehicle: [action, ...]}}``:
    the actions drive each vehicle from its start pose through its piece of the shortest true channel
    (empty for a vehicle without a piece)."""
    res = _oracle_split(mission, poses)
    if res is None:
        raise ValueError("the map has no true channel: no oracle plan")
    t, pieces, path, graphs, starts, transfers = res
    actions = {i: [] for i in range(mission.n)}
    for i, a, b in pieces:
        g, tr = graphs[i], transfers[id(graphs[i])]
        dist = g.distances_from([starts[i]])[0]
        # backward pass over the chain: best heading at each cell, then routes between them
        v = [dist[g.cell_states(path[a])]]
        for j in range(a, b):
            v.append(np.min(v[-1][:, None] + tr[j], axis=0))
        h = int(np.argmin(v[-1]))
        heads = [h]
        for j in range(b - 1, a - 1, -1):
            h = int(np.argmin(v[j - a] + tr[j][:, h]))
            heads.append(h)
        heads.reverse()
        states = [int(g.cell_states(path[a + j])[hh]) for j, hh in enumerate(heads)]
        cur = starts[i]
        for s in states:
            if s != cur:
                acts, _ = g.route(cur, [s])
                actions[i] += acts
            cur = s
        if not actions[i]:  # its piece is its start cell: one move sounds it
            actions[i] = [g.moves.straight_action(int(starts[i]) % 8)]
    return {"time_cells": t, "pieces": pieces, "actions": actions}


# --------------------------------------------------------------------------- the columns
def mission_bounds(mission, poses=None) -> dict:
    """``{"bound_s", "oracle_s", "L_m", "D_m", "oracle_travel_s"}`` of a reset mission (NaN without a
    true channel or for a fusion whose epochs are unknown); ``poses``: the start poses, default the vehicles'
    poses now (call it right after reset, or pass them)."""
    from channel_env.grid import path_length_cells

    nan = {"bound_s": math.nan, "oracle_s": math.nan, "L_m": math.nan, "D_m": math.nan,
           "oracle_travel_s": math.nan}
    bathy = mission.bathy
    path = bathy.true_channel(mission.threshold_ft)
    ep = _epoch_params(mission)
    if path is None or ep is None:
        return nan
    speed = float(mission.cfg["speed_mps"])
    cell_s = bathy.cell_size_m / speed
    L = path_length_cells(path) * bathy.cell_size_m
    D = goal_entry_cells(mission, poses) * bathy.cell_size_m
    travel = max(L / (mission.n * speed), D / speed)
    t_cells = _oracle_split(mission, poses)[0]
    return {"bound_s": first_epoch_at_or_after(travel, ep),
            "oracle_s": epoch_with_data_of(t_cells * cell_s, ep),
            "L_m": L, "D_m": D, "oracle_travel_s": t_cells * cell_s}


def env_bounds(scenario, vehicles: int, env: dict, seed: int) -> dict:
    """:func:`mission_bounds` of a fresh env (``scenario``, ``vehicles``, env options) reset with ``seed``."""
    import channel_env

    e = channel_env.parallel_env(scenario=scenario, n_vehicles=int(vehicles), **env)
    try:
        e.reset(seed=int(seed))
        return mission_bounds(e.unwrapped.mission)
    finally:
        e.close()


def _recorded_env(cfg: dict) -> dict:
    """The runs' env options: ``config.json``'s ``env``, plus any key its full ``env_config`` holds off
    the default that ``env`` lacks (folders written before ``env`` recorded every option given, e.g.
    the estimator of ``paper-fast_gpr-sample``); keys the env no longer has are left out."""
    from channel_env.config import default_config

    env = dict(cfg.get("env") or {})
    defaults = default_config()
    for k, v in (cfg.get("env_config") or {}).items():
        if k in defaults and k not in env and k != "render_vehicle" and v != defaults[k] \
                and json.dumps(v, default=str) != json.dumps(defaults[k], default=str) and (v or defaults[k]):
            env[k] = v
    return env


def fill_rows(rows: list[dict], cfg: dict, cache_path=None) -> list[dict]:
    """Rows with ``bound_s`` / ``oracle_s`` computed where they are NaN (older ``results.csv`` files),
    from ``config.json``'s env, settings and options (the runs' own env); rows whose scenario is not a
    known one keep NaN (the report shows n/a). ``cache_path``: a JSON file keeping the computed values
    (the report's ``bounds.json``), keyed by scenario, vehicles, env and, for ``random``, the seed."""
    import os

    from baselines.protocol import policy_settings

    need = [r for r in rows if not (math.isfinite(r.get("bound_s", math.nan))
                                    and math.isfinite(r.get("oracle_s", math.nan)))]
    if not need:
        return rows
    import channel_env

    cache: dict = {}
    if cache_path and os.path.exists(cache_path):
        with open(cache_path) as f:
            cache = json.load(f)
    n_cached = len(cache)
    known = set(channel_env.scenarios())
    given = _recorded_env(cfg)
    for r in need:
        scen = str(r["scenario"])
        if not (scen in known or scen.startswith("random")):
            continue
        env, _ = policy_settings(cfg.get("settings") or "default", r["policy"], given, cfg.get("options") or {})
        key = "|".join(["v1", scen, str(int(r["vehicles"])), json.dumps(env, sort_keys=True, default=str),
                        str(int(r["seed"])) if scen == "random" else ""])
        if key not in cache:
            b = env_bounds(scen, int(r["vehicles"]), env, int(r["seed"]))
            cache[key] = [b["bound_s"], b["oracle_s"]]
        r["bound_s"], r["oracle_s"] = (math.nan if v is None else float(v) for v in cache[key])
    if cache_path and len(cache) > n_cached:
        with open(cache_path, "w") as f:
            json.dump({k: [None if x is None or not math.isfinite(x) else x for x in v] for k, v in cache.items()}, f,
                      indent=0, sort_keys=True)
    return rows


__all__ = ["MAX_ORACLE_VEHICLES", "channel_goal_cells", "env_bounds", "epoch_with_data_of", "fill_rows",
           "first_epoch_at_or_after", "goal_entry_cells", "mission_bounds", "oracle_plan"]
