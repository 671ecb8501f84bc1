"""Observations: a fixed-shape float32 vector built from one vehicle's onboard state only.

The same shape for every map size, so one learned policy runs everywhere (and anything holding the
same onboard state, e.g. a hardware bridge, can build the same vector). Layout of
``obs["observation"]``, in order:

1. **window**: ``C x W x W`` (default 7 x 11 x 11, ``W`` = config ``window``), egocentric, grid-up
   (row 0 of the window is toward the start edge), the vehicle in the centre cell; cells off the grid
   are 0 in every channel.
2. **summary**: ``C x S x S`` (default 7 x 16 x 16, ``S`` = config ``summary_cells``): the whole map
   area-pooled (each summary cell is the area-weighted mean of the grid cells it overlaps).
3. **vector** (13): heading one-hot (8), row / (rows - 1), col / (cols - 1), time / max_time_s,
   min(time since the last map update / 400 s, 1), needs_action.
4. **actions** (``observation="v1"`` only, the default of ``channel_search_v1``): ``A x 16`` per-action
   features and 4 context values (``A`` = 3 heading moves or 8 waypoint moves), what each move does on the
   vehicle's own candidate channel (:mod:`channel_env.action_features`, the table there).
   ``observation="v0"`` leaves it out: the layout of ``channel_search_v0``.

| channel | meaning | range |
|---|---|---|
| 0 | (belief mean - threshold) / 10 ft | [-5, 5] (clipped) |
| 1 | log10(belief variance) / 4 | [-3, 3] (clipped) |
| 2 | log1p(own sample count) / 5 | [0, 3] (clipped) |
| 3 | navigable | {0, 1} |
| 4 | start cells | {0, 1} |
| 5 | goal cells | {0, 1} |
| 6 | teammates at their last-heard positions (node reports) | [0, 1] |

``obs["action_mask"]`` is an int8 array of the three actions (ahead-left, ahead, ahead-right).
:func:`split_observation` cuts a vector back into its named parts.

This module imports numpy only (no Gymnasium), so a vehicle's backseat computer builds the same vector
(``bridge.backseat``); the Gymnasium ``Box`` of the vector, from :data:`CHANNEL_LIMITS`, is in the
PettingZoo layer: :func:`channel_env.observation_space.observation_space`.
"""

from __future__ import annotations

import numpy as np

from channel_env import action_features

#: The observation layouts (config ``observation``): v0 = window + summary + vector; v1 adds the actions block.
LAYOUTS = ("v0", "v1")
N_CHANNELS = 7
N_VECTOR = 13
#: The ``(low, high)`` range of each channel (the table above).
CHANNEL_LIMITS = [(-5.0, 5.0), (-3.0, 3.0), (0.0, 3.0), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0)]
_UPDATE_SCALE_S = 400.0
#: log1p(count) / 5, clipped: a table, since counts are integers (the channel saturates at e^15 readings).
_COUNT_LUT = np.clip(np.log1p(np.arange(1 << 16)) / 5.0, *CHANNEL_LIMITS[2]).astype(np.float32)
_CHUNK = 512  # vehicles per refresh chunk (bounds build_many's temporaries)


def pooling_matrix(n_in: int, n_out: int) -> np.ndarray:
    """``(n_out, n_in)`` area-pooling weights: row k averages input cells over output interval k."""
    w = np.zeros((n_out, n_in))
    edges = np.linspace(0.0, n_in, n_out + 1)
    for k in range(n_out):
        a, b = edges[k], edges[k + 1]
        for j in range(int(np.floor(a)), min(n_in, int(np.ceil(b)))):
            w[k, j] = max(0.0, min(b, j + 1) - max(a, j))
        w[k] /= w[k].sum()
    return w


def observation_size(window: int, summary_cells: int, observation: str = "v0", n_actions: int = 3) -> int:
    """The length of ``obs["observation"]`` for a layout (``"v0"`` / ``"v1"``) and its sizes."""
    if observation not in LAYOUTS:
        raise ValueError(f"observation {observation!r}: choose one of {list(LAYOUTS)}")
    n = N_CHANNELS * (int(window) ** 2 + int(summary_cells) ** 2) + N_VECTOR
    return n + (action_features.block_size(n_actions) if observation == "v1" else 0)


def split_observation(obs: np.ndarray, config=None, *, window: int | None = None,
                      summary_cells: int | None = None, observation: str | None = None,
                      n_actions: int | None = None) -> dict[str, np.ndarray]:
    """Named views of an observation vector: ``window`` (C, W, W), ``summary`` (C, S, S), ``vector``, and
    for the v1 layout ``actions`` (A, 16) and ``context`` (4).

    The sizes come from ``config`` (the env's ``env.unwrapped.config``, or any mapping with ``window``,
    ``summary_cells`` and ``observation``), or from the keyword arguments (without ``observation``: v0
    when the length is v0's, else v1; without ``n_actions``: as many as the v1 block's length holds); a
    vector of another length raises.
    """
    if config is not None:
        window = config["window"] if window is None else window
        summary_cells = config["summary_cells"] if summary_cells is None else summary_cells
        observation = config.get("observation", "v0") if observation is None else observation
    if window is None or summary_cells is None:
        raise TypeError("split_observation needs the env's config (split_observation(obs, env.unwrapped.config)) "
                        "or both window= and summary_cells=")
    w, s = int(window), int(summary_cells)
    a, b = N_CHANNELS * w * w, N_CHANNELS * s * s
    obs = np.asarray(obs)
    if observation is None:   # the layout the length says (v0, else v1 with n_actions)
        observation = "v0" if obs.shape[-1] == observation_size(w, s) else "v1"
    if n_actions is None:
        extra = obs.shape[-1] - observation_size(w, s) - action_features.N_CONTEXT
        n_actions = extra // action_features.N_FEATURES if extra > 0 and extra % action_features.N_FEATURES == 0 else 3
    n = observation_size(w, s, observation, n_actions)
    if obs.shape[-1] != n:
        raise ValueError(f"observation has {obs.shape[-1]} values; window={w}, summary_cells={s}, "
                         f"observation={observation!r} give {n}")
    v = a + b + N_VECTOR
    out = {"window": obs[..., :a].reshape(*obs.shape[:-1], N_CHANNELS, w, w),
           "summary": obs[..., a:a + b].reshape(*obs.shape[:-1], N_CHANNELS, s, s),
           "vector": obs[..., a + b:v]}
    if observation == "v1":
        k = n_actions * action_features.N_FEATURES
        out["actions"] = obs[..., v:v + k].reshape(*obs.shape[:-1], n_actions, action_features.N_FEATURES)
        out["context"] = obs[..., v + k:]
    return out


class ObservationBuilder:
    """Builds observations for one mission map, for any number of vehicles at once.

    :meth:`build_many` builds the vectors of K vehicles as array programs over ``[K, ...]`` (the env's
    vehicles of a mission, or the vector core's B x N vehicles when its missions share one map);
    :meth:`build` is it for one vehicle. A vehicle is a *slot*, keyed by any hashable ``key`` (default
    its belief view's name); each slot caches its belief channels, refreshed when its belief version or
    sample count changes; :meth:`forget` drops slots (a host that reuses keys for a new mission)."""

    def __init__(self, geometry, *, window: int, summary_cells: int, max_time_s: float, observation: str = "v0",
                 n_actions: int = 3):
        self.geometry = geometry
        self.layout = observation
        self.n_actions = int(n_actions)
        self._actions = action_features.ActionFeatures(geometry) if observation == "v1" else None
        self.W = int(window)
        self.S = int(summary_cells)
        self.max_time_s = float(max_time_s)
        self.rows, self.cols = geometry.shape
        self.pad = self.W // 2
        self.wr = pooling_matrix(self.rows, self.S)
        self.wc = pooling_matrix(self.cols, self.S)
        self._wr32 = self.wr.astype(np.float32)
        self._wc32 = self.wc.astype(np.float32)
        self.size = observation_size(self.W, self.S, observation, self.n_actions)
        self._v0_size = observation_size(self.W, self.S)
        p = self.pad
        static = np.stack([geometry.navigable, geometry.start_mask, geometry.goal_mask]).astype(np.float32)
        self._static_pad = np.pad(static, ((0, 0), (p, p), (p, p)))
        self._static_sum = self._pool(static)
        self._nav = np.asarray(geometry.navigable, dtype=bool)
        self._slots: dict = {}
        self._free: list[int] = []
        self._padded = np.zeros((0, 6, self.rows + 2 * p, self.cols + 2 * p), dtype=np.float32)
        self._template = np.zeros((0, self.size), dtype=np.float32)
        self._version = np.zeros(0, dtype=object)
        self._count = np.zeros(0, dtype=np.int64)

    def fits(self, geometry, observation: str = "v0", n_actions: int = 3) -> bool:
        """Whether this builder serves ``geometry`` too (the same grid, masks and threshold) with this
        layout and action count."""
        g = self.geometry
        if observation != self.layout or int(n_actions) != self.n_actions:
            return False
        return g is geometry or (g.shape == geometry.shape and g.threshold_ft == geometry.threshold_ft
                                 and all(np.array_equal(getattr(g, k), getattr(geometry, k))
                                         for k in ("navigable", "start_mask", "goal_mask")))

    def _pool(self, maps: np.ndarray) -> np.ndarray:
        """Area-pool the last two axes (rows, cols) to (S, S)."""
        return np.matmul(np.matmul(self.wr, maps), self.wc.T).astype(np.float32)

    def _slot(self, key) -> int:
        k = self._slots.get(key)
        if k is not None:
            return k
        if not self._free:
            self.reserve(2 * len(self._count) or 4)
        k = self._slots[key] = self._free.pop()
        self._version[k] = None
        self._count[k] = -1
        return k

    def reserve(self, n_slots: int) -> None:
        """Room for at least ``n_slots`` vehicles (one allocation; a host that knows its batch calls it)."""
        n = len(self._count)
        grow = int(n_slots) - n
        if grow <= 0:
            return
        nw, ns = N_CHANNELS * self.W ** 2, N_CHANNELS * self.S ** 2
        padded = np.zeros((n + grow,) + self._padded.shape[1:], dtype=np.float32)
        padded[:n] = self._padded
        padded[n:, 3:] = self._static_pad
        template = np.zeros((n + grow, self.size), dtype=np.float32)
        template[:n] = self._template
        template[n:, nw:nw + ns].reshape(grow, N_CHANNELS, self.S, self.S)[:, 3:6] = self._static_sum
        self._padded, self._template = padded, template
        self._version = np.concatenate([self._version, np.full(grow, None, dtype=object)])
        self._count = np.concatenate([self._count, np.full(grow, -1, dtype=np.int64)])
        self._free = list(range(n + grow - 1, n - 1, -1)) + self._free

    def forget(self, keys) -> None:
        """Drop these slots (their caches): the next build of a key starts afresh."""
        keys = list(keys)
        for key in keys:
            k = self._slots.pop(key, None)
            if k is not None:
                self._free.append(k)
        if self._actions is not None:
            self._actions.forget(keys)

    def _refresh(self, slots: np.ndarray, views) -> None:
        """Recompute the cached belief channels (0-2, window source and pooled summary) of the slots
        whose belief version or sample count changed."""
        p, R, C, S = self.pad, self.rows, self.cols, self.S
        nw, ns = N_CHANNELS * self.W ** 2, N_CHANNELS * S * S
        versions = [v.version for v in views]
        counts = np.array([v.n_samples for v in views], dtype=np.int64)
        stale_b = [j for j, (k, ver) in enumerate(zip(slots, versions)) if self._version[k] != ver]
        stale_c = np.flatnonzero(self._count[slots] != counts)
        summary = self._template[:, nw:nw + ns].reshape(-1, N_CHANNELS, S, S)
        thr = self.geometry.threshold_ft
        for at in range(0, len(stale_b), _CHUNK):  # in chunks: bounded temporaries at any K
            part = stale_b[at:at + _CHUNK]
            ks = slots[part]
            m = np.clip((np.stack([views[j].mean for j in part]) - thr) / 10.0, *CHANNEL_LIMITS[0])
            v = np.clip(np.log10(np.maximum(np.stack([views[j].var for j in part]), 1e-12)) / 4.0, *CHANNEL_LIMITS[1])
            inner = np.stack([np.where(self._nav, m, 0.0), np.where(self._nav, v, 0.0)], axis=1).astype(np.float32)
            self._padded[ks, :2, p:p + R, p:p + C] = inner
            summary[ks, :2] = self._pool(inner)
            for j in part:
                self._version[slots[j]] = versions[j]
        for at in range(0, stale_c.size, _CHUNK):
            part = stale_c[at:at + _CHUNK]
            ks = slots[part]
            cnt = np.stack([views[j].sample_count for j in part])
            lut = _COUNT_LUT[np.minimum(cnt, _COUNT_LUT.size - 1)]  # 0 where never sounded
            self._padded[ks, 2, p:p + R, p:p + C] = lut
            summary[ks, 2] = self._pool(lut)
            self._count[ks] = counts[part]

    def build_many(self, views, rows, cols, headings, t, needs_action, teammate_cells, keys=None,
                   moves=None) -> np.ndarray:
        """``[K, size]`` float32: the observations of K vehicles on this map. ``views``: their belief
        views; ``rows``, ``cols``, ``headings``: their poses; ``t``: mission times (a number or K);
        ``needs_action``: K bools; ``teammate_cells``: per vehicle a list of ``(row, col)``; ``keys``:
        the slots (default each view's name); ``moves``: their move tables (the v1 layout's actions block)."""
        W, S, p = self.W, self.S, self.pad
        nw, ns = N_CHANNELS * W * W, N_CHANNELS * S * S
        K = len(views)
        keys = [v.name for v in views] if keys is None else keys
        slots = np.fromiter((self._slot(key) for key in keys), dtype=np.int64, count=K)
        self._refresh(slots, views)
        r = np.asarray(rows, dtype=np.int64)
        c = np.asarray(cols, dtype=np.int64)
        out = self._template[slots]
        ar = np.arange(W)
        win = self._padded[slots[:, None, None, None], np.arange(6)[None, :, None, None],
                           (r[:, None] + ar)[:, None, :, None], (c[:, None] + ar)[:, None, None, :]]
        out[:, :6 * W * W] = win.reshape(K, -1)
        n_mates = np.fromiter((len(m) for m in teammate_cells), dtype=np.int64, count=K)
        if n_mates.any():
            who = np.repeat(np.arange(K), n_mates)
            mc = np.array([rc for m in teammate_cells for rc in m], dtype=np.int64).reshape(-1, 2)
            dr, dc = mc[:, 0] - r[who] + p, mc[:, 1] - c[who] + p
            inw = (dr >= 0) & (dr < W) & (dc >= 0) & (dc < W)
            out[who[inw], 6 * W * W + dr[inw] * W + dc[inw]] = 1.0
            # each teammate's pooled footprint on the summary, summed per vehicle (capped at 1 when several)
            order = np.arange(who.size) - np.repeat(np.cumsum(n_mates) - n_mates, n_mates)
            a = np.zeros((K, S, int(n_mates.max())), dtype=np.float32)
            b = np.zeros((K, int(n_mates.max()), S), dtype=np.float32)
            a[who, :, order] = self._wr32[:, mc[:, 0]].T
            b[who, order, :] = self._wc32[:, mc[:, 1]].T
            sm6 = out[:, nw + 6 * S * S:nw + ns].reshape(K, S, S)
            sm6 += np.matmul(a, b)
            many = n_mates > 1
            if many.any():
                sm6[many] = np.minimum(sm6[many], 1.0)
        v = nw + ns
        kk = np.arange(K)
        out[kk, v + np.asarray(headings, dtype=np.int64)] = 1.0
        out[:, v + 8] = r / max(self.rows - 1, 1)
        out[:, v + 9] = c / max(self.cols - 1, 1)
        tt = np.broadcast_to(np.asarray(t, dtype=float), (K,))
        out[:, v + 10] = np.clip(tt / self.max_time_s, 0.0, 1.0)
        t_upd = np.fromiter((view.t_updated for view in views), dtype=float, count=K)
        out[:, v + 11] = np.clip((tt - t_upd) / _UPDATE_SCALE_S, 0.0, 1.0)
        out[:, v + 12] = np.asarray(needs_action, dtype=bool)
        if self._actions is not None:
            if moves is None:
                raise TypeError("the v1 observation needs each vehicle's move table: build_many(..., moves=[...])")
            out[:, self._v0_size:] = self._actions.build_many(views, moves, r, c, headings, tt, teammate_cells,
                                                              needs_action, keys)
        return out

    def build(self, view, row: int, col: int, heading: int, t: float, needs_action: bool,
              teammate_cells: list[tuple[int, int]], moves=None) -> np.ndarray:
        """One vehicle's observation: :meth:`build_many` of one (the v1 layout needs its move table ``moves``)."""
        return self.build_many([view], [row], [col], [heading], t, [needs_action], [teammate_cells],
                               moves=None if moves is None else [moves])[0]
