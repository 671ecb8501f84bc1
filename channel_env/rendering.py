"""# Rendering of a channel-search mission

What ``channel_env.ChannelSearchEnv.render()`` draws: three panels side by side, in the **grid frame** (x =
column, y = row, row 0 - the start edge - at the top), so a tilted map plots as its grid:

1. the ground-truth depth (ft) with the threshold contour;
2. the belief mean (ft) of one vehicle (config ``render_vehicle``), cells it has no data for in grey
   (variance above half the prior's), with the contour of its believed-deep region;
3. that vehicle's belief variance (ft^2, log scale).

On every panel: each vehicle's track (cell centres visited, then its current position, interpolated
along the move), its position with a heading arrow, the radio links in range now (lines between
vehicles, the render state's ``links``), the start cells (magenta outline) and goal cells (green
outline), and the found channel, if any, as a thick line (gold when valid in the ground truth, red
when not). The title gives the mission time, the belief version and whether a channel was found and
is valid. Depth colours are diverging around the threshold: blue is deeper, red shallower.

## Modes
``"rgb_array"``
    Headless: a :class:`matplotlib.figure.Figure` on its own Agg canvas (pyplot and GUI backends are
    never touched); :meth:`Renderer.render` returns an ``(H, W, 3)`` ``uint8`` array whose size is
    fixed for a map.
``"human"``
    A pyplot window (interactive mode) updated in place; :meth:`Renderer.render` returns None and
    pauses ``1 / render_fps`` seconds of wall time so a mission plays at the env's frame rate.

The figure and its artists are built once per map and vehicle count and updated in place between
frames (a new map, e.g. ``scenario="random"``, rebuilds them).

## Arguments
``Renderer(render_mode, *, dpi=80, panel_height_in=None)``: ``render_mode`` is ``"rgb_array"`` or
``"human"``; ``dpi`` the resolution; ``panel_height_in`` the height of a map panel in inches
(default: from the map's shape, about 4.5 in for a tall map).

``Renderer.render(env)`` draws an env's mission; ``Renderer.draw(state)`` draws a
:class:`channel_env.render_state.RenderState`, built from a mission or from anything else (the
bridge's log replay), so the renderer reads no simulator object.
"""

from __future__ import annotations

import math

import numpy as np

from channel_env import grid
from channel_env.render_state import RenderState

RENDER_MODES = ("human", "rgb_array")

#: Variance colour scale floor (ft^2).
VAR_FLOOR_FT2 = 1e-3


def _outline_segments(mask: np.ndarray) -> np.ndarray:
    """Segments (grid x = col, y = row) of the boundary of the cells set in ``mask``."""
    p = np.pad(mask, 1)
    inner = p[1:-1, 1:-1]
    segs = []
    # (neighbour slice, segment endpoints as offsets from the cell centre)
    sides = (
        (p[:-2, 1:-1], ((-0.5, -0.5), (0.5, -0.5))),   # up
        (p[2:, 1:-1], ((-0.5, 0.5), (0.5, 0.5))),      # down
        (p[1:-1, :-2], ((-0.5, -0.5), (-0.5, 0.5))),   # left
        (p[1:-1, 2:], ((0.5, -0.5), (0.5, 0.5))),      # right
    )
    for nb, ((x0, y0), (x1, y1)) in sides:
        rr, cc = np.nonzero(inner & ~nb)
        if len(rr):
            segs.append(np.stack([np.stack([cc + x0, rr + y0], -1), np.stack([cc + x1, rr + y1], -1)], 1))
    if not segs:
        return np.zeros((0, 2, 2))
    return np.concatenate(segs).astype(float)


class Renderer:
    """Draws a :class:`channel_env.ChannelSearchEnv`; see the module docstring."""

    def __init__(self, render_mode: str, *, dpi: float = 80, panel_height_in: float | None = None):
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode {render_mode!r} is not one of {list(RENDER_MODES)}")
        if not (isinstance(dpi, (int, float)) and math.isfinite(dpi) and dpi > 0):
            raise ValueError(f"dpi must be a positive number, got {dpi!r}")
        self.render_mode = render_mode
        self.dpi = float(dpi)
        self.panel_height_in = panel_height_in
        self.fig = None
        self._canvas = None
        self._key = None
        self._episode = None
        self._bathy = None
        self._prior_var = None
        self._belief_version = None
        self._belief_contour = None
        self._background = None
        self._bg_static = None
        self._dynamic = []
        self._belief_static = []

    # ----------------------------------------------------------------- public
    def render(self, env):
        """Draw ``env``'s mission now: an ``(H, W, 3)`` uint8 array (``rgb_array``) or None (``human``)."""
        m = env.mission
        if m is None:
            raise RuntimeError("call reset() before render()")
        k = int(env.config.get("render_vehicle", 0))
        state = RenderState.from_mission(m, k, getattr(env, "possible_agents", None))
        return self.draw(state, fps=float(getattr(env, "metadata", {}).get("render_fps", 4) or 4))

    def draw(self, s: RenderState, *, fps: float = 4.0):
        """Draw a :class:`channel_env.render_state.RenderState`: an ``(H, W, 3)`` uint8 array
        (``rgb_array``) or None (``human``, pausing ``1 / fps`` s)."""
        key = (s.n, s.vehicle, float(s.threshold_ft))
        if self.fig is None or key != self._key or s.bathy is not self._bathy or not self._figure_alive():
            self._build(s)
            self._key = key
            self._bathy = s.bathy
        self._update(s)
        if self.render_mode == "rgb_array":
            return self._blit()
        import matplotlib.pyplot as plt

        self.fig.canvas.draw_idle()
        plt.pause(1.0 / fps)
        return None

    def _blit(self) -> np.ndarray:
        # Blitting in three layers: the static figure (axes, ticks, colour bars, legend, truth) is
        # drawn in full once per figure; the belief layer on top of it once per belief version; the
        # moving artists on top of that every frame.
        canvas = self._canvas
        if self._bg_static is None:
            canvas.draw()
            self._bg_static = canvas.copy_from_bbox(self.fig.bbox)
            self._background = None
        if self._background is None:
            canvas.restore_region(self._bg_static)
            for a in self._belief_layer():
                self.fig.draw_artist(a)
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        else:
            canvas.restore_region(self._background)
        for a in self._dynamic:
            self.fig.draw_artist(a)
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the figure (closes the window in ``human`` mode)."""
        if self.fig is not None and self.render_mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self.fig)
        self.fig = None
        self._canvas = None
        self._key = None
        self._bathy = None
        self._episode = None
        self._belief_contour = None
        self._background = None
        self._bg_static = None
        self._dynamic = []
        self._belief_static = []

    # ----------------------------------------------------------------- figure

    def _belief_layer(self) -> list:
        layer = [self.images[1], self.images[2]]
        if self._belief_contour is not None:
            layer.append(self._belief_contour)
        return layer + self._belief_static

    def _figure_alive(self) -> bool:
        if self.render_mode != "human":
            return True
        import matplotlib.pyplot as plt

        return plt.fignum_exists(self.fig.number)

    def _new_figure(self, size):
        if self.render_mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=size, dpi=self.dpi)
            self._canvas = FigureCanvasAgg(fig)
            return fig
        import matplotlib.pyplot as plt

        if self.fig is not None:
            plt.close(self.fig)
        plt.ion()
        fig = plt.figure(figsize=size, dpi=self.dpi)
        self._canvas = fig.canvas
        fig.show()
        return fig

    def _layout(self, rows: int, cols: int):
        """Figure size (in) and the axes / colourbar rectangles (figure fractions), fixed per map."""
        aspect = cols / rows  # panel width / height
        ph = self.panel_height_in
        if ph is None:
            ph = min(4.5, 5.5 / aspect)
        ph = float(np.clip(ph, 1.5, 8.0))
        pw = ph * aspect
        if pw > 6.0:
            pw, ph = 6.0, 6.0 / aspect
        if pw < 1.6:
            pw = 1.6
            ph = min(8.0, pw / aspect)
        ml, gap, cbw, cbgap, mr = 0.45, 0.95, 0.14, 0.08, 0.55
        top, bottom = 0.85, 0.75
        width = ml + 3 * pw + 2 * gap + cbgap + cbw + mr
        height = bottom + ph + top
        axes, cbars = [], []
        for j in range(3):
            x0 = ml + j * (pw + gap)
            axes.append((x0 / width, bottom / height, pw / width, ph / height))
            cbars.append(((x0 + pw + cbgap) / width, bottom / height, cbw / width, ph / height))
        return (width, height), axes, cbars

    def _build(self, s: RenderState) -> None:
        """The figure for a map and a team: panels, static overlays, vehicle artists, legend."""
        b = s.bathy
        rows, cols = b.shape
        size, axes_rects, cbar_rects = self._layout(rows, cols)
        self.fig = self._new_figure(size)
        self._episode = None
        self._belief_version = None
        self._belief_contour = None
        self._nav = np.asarray(b.navigable)
        self._cell = float(b.cell_size_m)
        name = s.names[s.vehicle] if s.vehicle < s.n else f"vehicle {s.vehicle}"
        self._build_panels(b, float(s.threshold_ft), name, axes_rects, cbar_rects)
        self._build_vehicles(b, s.n)
        self._build_legend(s.names, s.n)
        self.title = self.fig.suptitle("", fontsize=10, y=0.985)
        self._dynamic = [*self.links, *(t for tr in self.tracks for t in tr), *self.channel_lines, *self.arrows,
                         *self.dots, self.title]
        if self.render_mode == "rgb_array":
            for a in [*self._dynamic, *self._belief_layer()]:
                a.set_animated(True)
        self._background = None
        self._bg_static = None

    def _build_panels(self, b, thr: float, name: str, axes_rects, cbar_rects) -> None:
        """The three map panels with their images and colour bars, and the truth's threshold contour."""
        import matplotlib as mpl
        from matplotlib.colors import LogNorm, TwoSlopeNorm

        fig = self.fig
        rows, cols = b.shape
        depth = np.asarray(b.depth_ft, dtype=float)
        lo = min(0.0, float(np.nanmin(depth)), thr - 1.0)
        hi = max(float(np.nanmax(depth)), thr + 1.0)
        self._depth_norm = TwoSlopeNorm(vcenter=thr, vmin=lo, vmax=hi)
        cmap_depth = mpl.colormaps["RdBu"].with_extremes(bad="0.8")
        cmap_var = mpl.colormaps["viridis"].with_extremes(bad="0.8")
        extent = (-0.5, cols - 0.5, rows - 0.5, -0.5)
        titles = ["truth depth (ft)", f"{name} belief mean (ft)", f"{name} belief variance (ft$^2$)"]
        if abs(b.rotation_deg) > 1e-9:
            titles[0] += f"\ngrid frame, map rotated {b.rotation_deg:g} deg"
        else:
            titles[1] += "\ngrey: no data"
        self.axes = []
        self.images = []
        blank = np.full((rows, cols), np.nan)
        for j in range(3):
            ax = fig.add_axes(axes_rects[j])
            ax.set_xlim(-0.5, cols - 0.5)
            ax.set_ylim(rows - 0.5, -0.5)
            ax.set_aspect("equal", adjustable="box")
            ax.set_title(titles[j], fontsize=9)
            ax.tick_params(labelsize=7, length=2)
            ax.set_xlabel("column", fontsize=8, labelpad=1)
            if j == 0:
                ax.set_ylabel("row (start edge at top)", fontsize=8, labelpad=1)
            if j < 2:
                data = depth if j == 0 else blank
                im = ax.imshow(data, cmap=cmap_depth, norm=self._depth_norm, extent=extent,
                               interpolation="nearest", origin="upper")
            else:
                vmax = max(10.0 * VAR_FLOOR_FT2, 1e4)
                im = ax.imshow(blank, cmap=cmap_var, norm=LogNorm(VAR_FLOOR_FT2, vmax), extent=extent,
                               interpolation="nearest", origin="upper")
            cax = fig.add_axes(cbar_rects[j])
            cb = fig.colorbar(im, cax=cax)
            cb.ax.tick_params(labelsize=7, length=2)
            if j < 2:
                cb.ax.axhline(thr, color="k", lw=1.0)
            self.axes.append(ax)
            self.images.append(im)
        self._cbar_var = cb
        # truth: threshold contour (static)
        filled = np.where(self._nav, depth, lo)
        if (filled >= thr).any() and (filled < thr).any():
            self.axes[0].contour(np.arange(cols), np.arange(rows), filled, levels=[thr], colors="k",
                                 linewidths=1.0)

    def _build_vehicles(self, b, n: int) -> None:
        """Per panel: the survey polygon, start and goal outlines (static), links, tracks, dots, heading
        arrows and the channel line (moving)."""
        import matplotlib as mpl
        from matplotlib.collections import LineCollection

        poly = np.asarray(b.polygon_xy_m, dtype=float)
        uv = b.local_to_grid(poly)
        px = uv[:, 0] / b.cell_size_m - 0.5
        py = -uv[:, 1] / b.cell_size_m - 0.5
        start_segs = _outline_segments(np.asarray(b.start_mask))
        goal_segs = _outline_segments(np.asarray(b.goal_mask))
        cmap_v = mpl.colormaps["tab10"]
        self._colors = [cmap_v(i % 10) for i in range(n)]
        self.tracks, self.dots, self.arrows, self.links, self.channel_lines = [], [], [], [], []
        self._belief_static = []
        for j, ax in enumerate(self.axes):
            static = [
                ax.plot(np.r_[px, px[:1]], np.r_[py, py[:1]], color="0.35", lw=0.8, ls=":")[0],
                ax.add_collection(LineCollection(start_segs, colors="magenta", linewidths=2.0, zorder=3)),
                ax.add_collection(LineCollection(goal_segs, colors="limegreen", linewidths=2.0, zorder=3)),
            ]
            if j > 0:
                self._belief_static += static
            links = LineCollection([], colors="0.15", linewidths=1.0, linestyles="--", zorder=4, alpha=0.8)
            ax.add_collection(links)
            self.links.append(links)
            tr = [ax.plot([], [], color=self._colors[i], lw=1.3, alpha=0.9, zorder=5)[0] for i in range(n)]
            self.tracks.append(tr)
            dots = ax.scatter(np.zeros(n), np.zeros(n), s=36, c=self._colors, edgecolors="k", linewidths=0.8,
                              zorder=7)
            self.dots.append(dots)
            q = ax.quiver(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), color=self._colors, angles="xy",
                          scale_units="xy", scale=1.0, width=0.012, headwidth=3.5, headlength=4,
                          headaxislength=3.5, edgecolor="k", linewidth=0.5, zorder=6)
            self.arrows.append(q)
            (ch,) = ax.plot([], [], color="gold", lw=4.0, solid_capstyle="round", zorder=6, alpha=0.9)
            self.channel_lines.append(ch)

    def _build_legend(self, names, n: int) -> None:
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=self._colors[i], marker="o", lw=1.3, markersize=5,
                          markeredgecolor="k", label=str(names[i]) if i < len(names) else f"v{i}")
                   for i in range(n)]
        handles += [Line2D([], [], color="magenta", lw=2, label="start"),
                    Line2D([], [], color="limegreen", lw=2, label="goal"),
                    Line2D([], [], color="0.15", lw=1, ls="--", label="link in range"),
                    Line2D([], [], color="gold", lw=4, label="channel found")]
        self.fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=7,
                        frameon=False, bbox_to_anchor=(0.5, 0.0), handlelength=1.8, columnspacing=1.2)

    # ----------------------------------------------------------------- frame
    def _grid_xy(self, bathy, xy: np.ndarray) -> np.ndarray:
        """Local metres -> plot coordinates (col, row) of fractional cells."""
        uv = bathy.local_to_grid(xy)
        return np.stack([uv[:, 0] / self._cell - 0.5, -uv[:, 1] / self._cell - 0.5], axis=1)

    def _update(self, s: RenderState) -> None:
        if self._episode is not s.episode or self._episode is None:
            self._episode = s.episode
            self._belief_version = None
            self._prior_var = float(s.prior_var_ft2)
            vmax = max(self._prior_var, 10.0 * VAR_FLOOR_FT2)
            if self.images[2].norm.vmax != vmax:
                self.images[2].norm.vmax = vmax
                self._bg_static = None  # the colour bar changed
        if s.belief_version != self._belief_version or self._belief_version is None:
            self._update_belief(s)
        n = s.n
        pos = self._grid_xy(s.bathy, np.asarray(s.positions_xy_m, dtype=float))
        alive = np.asarray(s.alive, dtype=bool)
        heads = np.asarray(s.headings, dtype=np.int64) % 8
        d = grid.HEADING_OFFSETS[heads].astype(float)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        u, v = d[:, 1] * 1.3, d[:, 0] * 1.3
        u[~alive] = 0.0
        v[~alive] = 0.0
        ii, jj = np.nonzero(np.triu(np.asarray(s.links, dtype=bool), 1))
        link_segs = np.stack([pos[ii], pos[jj]], axis=1) if len(ii) else np.zeros((0, 2, 2))
        track_xy = []
        for i in range(n):
            cells = np.asarray(s.tracks[i], dtype=float).reshape(-1, 2)
            track_xy.append((np.r_[cells[:, 1], pos[i, 0]], np.r_[cells[:, 0], pos[i, 1]]))
        ch = s.channel
        if ch is not None and len(ch):
            cc = np.asarray(ch, dtype=float).reshape(-1, 2)
            ch_x, ch_y = cc[:, 1], cc[:, 0]
        else:
            ch_x = ch_y = np.zeros(0)
        valid = bool(s.valid) if ch is not None else False
        ch_color = "gold" if valid else "red"
        facecolors = [c if a else (0.6, 0.6, 0.6, 0.5) for c, a in zip(self._colors, alive)]
        for p in range(3):
            for i, (xs, ys) in enumerate(track_xy):
                self.tracks[p][i].set_data(xs, ys)
            self.dots[p].set_offsets(pos)
            self.dots[p].set_facecolors(facecolors)
            self.arrows[p].set_offsets(pos)
            self.arrows[p].set_UVC(u, v)
            self.links[p].set_segments(link_segs)
            self.channel_lines[p].set_data(ch_x, ch_y)
            self.channel_lines[p].set_color(ch_color)
        if ch is not None:
            state = f"channel found ({'valid' if valid else 'NOT valid'} in truth)"
        elif s.truncated:
            state = "time limit, no channel"
        elif s.done:
            state = "mission over, no channel"
        else:
            state = "searching"
        self.title.set_text(f"t = {s.t:7.1f} s   |   belief v{s.belief_version} (updated {s.belief_updated_s:.0f} s)"
                            f"   |   {state}")

    def _update_belief(self, s: RenderState) -> None:
        nav = self._nav
        self._belief_version = s.belief_version
        self._background = None
        mean = np.asarray(s.belief_mean, dtype=float)
        var = np.asarray(s.belief_var, dtype=float)
        known = var < 0.5 * self._prior_var
        self.images[1].set_data(np.where(nav & known, mean, np.nan))
        self.images[2].set_data(np.where(nav, np.maximum(var, VAR_FLOOR_FT2), np.nan))
        if self._belief_contour is not None:
            self._belief_contour.remove()
            self._belief_contour = None
        thr = float(s.threshold_ft)
        deep = (nav & (mean >= thr)).astype(float)
        if deep.any() and not deep.all():
            rows, cols = deep.shape
            self._belief_contour = self.axes[1].contour(np.arange(cols), np.arange(rows), deep,
                                                        levels=[0.5], colors="k", linewidths=1.0)
            self._belief_contour.set_animated(self.render_mode == "rgb_array")
