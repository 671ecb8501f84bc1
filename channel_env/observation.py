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
    """Builds observations for one mission map; one cache entry per vehicle."""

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
        self._cache: dict[str, dict] = {}
        self._stamps: dict[int, np.ndarray] = {}

    def _pool(self, maps: np.ndarray) -> np.ndarray:
        return np.matmul(np.matmul(self.wr, maps), self.wc.T).astype(np.float32)

    def _belief_maps(self, view):
        """Padded window source (channels 0-5) and an output template holding the pooled summary
        (channels 0-5), cached per vehicle and refreshed when its belief or sample count changes."""
        c = self._cache.get(view.name)
        p = self.pad
        nw, ns = N_CHANNELS * self.W ** 2, N_CHANNELS * self.S ** 2
        if c is None:
            padded = np.zeros((6, self.rows + 2 * p, self.cols + 2 * p), dtype=np.float32)
            padded[3:] = self._static_pad
            template = np.zeros(self.size, dtype=np.float32)
            template[nw:nw + ns].reshape(N_CHANNELS, self.S, self.S)[3:6] = self._static_sum
            c = self._cache[view.name] = {"version": None, "count": None, "padded": padded,
                                          "template": template}
        summary = c["template"][nw:nw + ns].reshape(N_CHANNELS, self.S, self.S)
        nav = self.geometry.navigable
        inner = c["padded"][:, p:p + self.rows, p:p + self.cols]
        if c["version"] != view.version:
            thr = self.geometry.threshold_ft
            m = np.clip((view.mean - thr) / 10.0, *CHANNEL_LIMITS[0])
            v = np.clip(np.log10(np.maximum(view.var, 1e-12)) / 4.0, *CHANNEL_LIMITS[1])
            inner[0] = np.where(nav, m, 0.0)
            inner[1] = np.where(nav, v, 0.0)
            summary[:2] = self._pool(inner[:2])
            c["version"] = view.version
        total = view.n_samples
        if c["count"] != total:
            inner[2] = _COUNT_LUT[np.minimum(view.sample_count, _COUNT_LUT.size - 1)]  # 0 where never sounded
            summary[2] = self._pool(inner[2])
            c["count"] = total
        return c["padded"], c["template"]

    def _stamp(self, r: int, c: int) -> np.ndarray:
        """Pooled footprint of one cell on the summary grid (cached)."""
        key = r * self.cols + c
        st = self._stamps.get(key)
        if st is None:
            st = self._stamps[key] = np.outer(self._wr32[:, r], self._wc32[:, c])
        return st

    def build(self, view, row: int, col: int, heading: int, t: float, needs_action: bool,
              teammate_cells: list[tuple[int, int]], moves=None) -> np.ndarray:
        """The observation vector; the v1 layout needs the vehicle's move table ``moves``."""
        W, S = self.W, self.S
        nw, ns = N_CHANNELS * W * W, N_CHANNELS * S * S
        padded, template = self._belief_maps(view)
        out = template.copy()
        out[:6 * W * W].reshape(6, W, W)[:] = padded[:, row:row + W, col:col + W]
        if teammate_cells:
            win6 = out[6 * W * W:nw].reshape(W, W)
            sm6 = out[nw + 6 * S * S:nw + ns].reshape(S, S)
            for r, c in teammate_cells:
                dr, dc = r - row + self.pad, c - col + self.pad
                if 0 <= dr < W and 0 <= dc < W:
                    win6[dr, dc] = 1.0
                sm6 += self._stamp(r, c)
            if len(teammate_cells) > 1:
                np.minimum(sm6, 1.0, out=sm6)
        v = nw + ns
        out[v + heading] = 1.0
        out[v + 8] = row / max(self.rows - 1, 1)
        out[v + 9] = col / max(self.cols - 1, 1)
        out[v + 10] = min(max(t / self.max_time_s, 0.0), 1.0)
        out[v + 11] = min(max((t - view.t_updated) / _UPDATE_SCALE_S, 0.0), 1.0)
        out[v + 12] = 1.0 if needs_action else 0.0
        if self._actions is not None:
            if moves is None:
                raise TypeError("the v1 observation needs the vehicle's move table: build(..., moves=...)")
            out[self._v0_size:] = self._actions.build(view, moves, row, col, heading, t, teammate_cells,
                                                      deciding=needs_action)
        return out
