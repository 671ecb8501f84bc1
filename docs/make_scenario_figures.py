"""Draw every built-in scenario into ``docs/scenarios/<name>.png``.

Each picture: the true depth (ft) with a colour bar, the threshold contour (20 ft), the start edge
(magenta), the goal edge (green) and the true shortest channel (white), in the MOOS local frame
(metres east / north of the datum). Run from the repository root::

    python docs/make_scenario_figures.py            # all fixed scenarios
    python docs/make_scenario_figures.py paper-4    # some of them
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from channel_env.maps import make_scenario, scenarios  # noqa: E402

OUT = Path(__file__).resolve().parent / "scenarios"


def cell_polygons(b):
    rows, cols = b.shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    rr, cc = rr.ravel(), cc.ravel()
    cs = b.cell_size_m
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    uv = np.stack([np.stack([(cc + dc) * cs, -(rr + dr) * cs], 1) for dc, dr in corners], 1)
    return b.grid_to_local(uv), rr, cc


def draw(name: str, tiling: str = "aligned", out: Path = OUT) -> Path:
    b = make_scenario(name, tiling=tiling)
    polys, rr, cc = cell_polygons(b)
    d = b.depth_ft[rr, cc]
    keep = np.isfinite(d)
    fig, ax = plt.subplots(figsize=(6.0, 6.6))
    pc = PolyCollection(polys[keep], array=d[keep], cmap="viridis_r", edgecolors="none")
    pc.set_clim(6, 26)
    ax.add_collection(pc)
    fig.colorbar(pc, ax=ax, label="depth (ft)", shrink=0.8)
    # Threshold contour on the cell centres (in grid coordinates, mapped to local).
    cs = b.cell_size_m
    u = (np.arange(b.shape[1]) + 0.5) * cs
    v = -(np.arange(b.shape[0]) + 0.5) * cs
    uu, vv = np.meshgrid(u, v)
    xy = b.grid_to_local(np.stack([uu, vv], -1))
    ax.contour(xy[..., 0], xy[..., 1], np.nan_to_num(b.depth_ft, nan=0.0), levels=[b.threshold_ft],
               colors="red", linewidths=1.2)
    for cells, colour, label in ((b.start_cells, "magenta", "start"), (b.goal_cells, "limegreen", "goal")):
        p = b.cell_center_xy(cells[:, 0], cells[:, 1])
        ax.plot(p[:, 0], p[:, 1], "s", color=colour, ms=3.5, label=f"{label} cells")
    poly = np.vstack([b.polygon_xy_m, b.polygon_xy_m[:1]])
    ax.plot(poly[:, 0], poly[:, 1], "k-", lw=0.8)
    ch = b.true_channel()
    if ch is not None:
        p = b.cell_center_xy(*np.asarray(ch).T)
        ax.plot(p[:, 0], p[:, 1], "w-", lw=2.0, label="true channel")
    ax.plot([], [], "r-", label=f"{b.threshold_ft:g} ft contour")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x east of datum (m)")
    ax.set_ylabel("y north of datum (m)")
    ax.set_title(f"{name}: {b.shape[0]} x {b.shape[1]} cells of {cs:g} m" + (f" ({tiling})" if tiling != "aligned" else ""),
                 fontsize=10)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.8)
    out.mkdir(parents=True, exist_ok=True)
    stem = name.replace(":", "-")
    path = out / (f"{stem}.png" if tiling == "aligned" else f"{stem}-{tiling}.png")
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv: list[str]) -> int:
    names = argv or [n for n in scenarios() if n != "random"] + ["random:1", "random:2", "random:3"]
    for n in names:
        print(draw(n))
    if not argv:
        print(draw("paper-4", "bbox"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
