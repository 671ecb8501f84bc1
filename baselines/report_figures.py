"""The benchmark report's figures (:func:`baselines.report.write_report` draws them through :func:`figures`).

* ``fig3_mission_times.{png,svg}``: mean (marker), bootstrap 95 % CI (thick bar) and range (thin bar)
  of the mission times, timeouts left out and counted above each bar, with the full-coverage lawnmower
  time (:func:`channel_env.coverage.lawnmower_time_s`, cached in ``coverage.json``).
* ``fig4_time_on_channel.{png,svg}``: time on the final channel path / total survey time.
* ``channels_<scenario>.{png,svg}``: the found channels drawn over the true depths, a panel per method,
  per :data:`MAP_FIGURES` choice; :func:`file_stem` makes the name safe on every file system.

A figure with nothing to show (every run timed out, no channel found) says so in its axes.
"""

from __future__ import annotations

import json
import os

import numpy as np

from baselines.report_compare import LABEL as _LABEL


def _is_random(name) -> bool:
    return str(name).strip() == "random"

_COLOR = {"lawnmower": "tab:gray", "ucb": "tab:orange", "mvi": "tab:green", "pbacs": "tab:blue",
          "pursuit": "tab:red"}


def _legend(ax):
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _coverage(out, scenarios, vehicles, speed) -> dict:
    """{model: {n: mean full-lawnmower seconds over the fixed scenarios}}, cached in coverage.json."""
    path = os.path.join(out, "coverage.json")
    cache = {}
    if os.path.exists(path):
        with open(path) as f:
            cache = json.load(f)
    try:
        from baselines.execute import scenario_map
        from channel_env import make_scenario
        from channel_env.coverage import lawnmower_time_s
    except ImportError:
        return {}
    changed = False
    res = {"moves": {}, "waypoints": {}}
    for n in vehicles:
        for model in res:
            vals = []
            for s in scenarios:
                if _is_random(s):
                    continue
                k = f"v1|{s}|{n}|{speed}|{model}"  # v1: the policy's time (coverage.py v1)
                if k not in cache:
                    try:
                        b = scenario_map(s)
                        cache[k] = lawnmower_time_s(make_scenario(b) if isinstance(b, str) else b, n, speed,
                                                    model=model)
                    except (OSError, ValueError, TypeError):
                        cache[k] = None
                    changed = True
                if cache[k] is not None:
                    vals.append(cache[k])
            if vals:
                res[model][n] = float(np.mean(vals))
    if changed:
        with open(path, "w") as f:
            json.dump(cache, f, indent=1)
    return {m: v for m, v in res.items() if v}


def _save(fig, out, stem) -> list[str]:
    names = []
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(out, f"{stem}.{ext}"), dpi=120, bbox_inches="tight")
        names.append(f"{stem}.{ext}")
    return names


def _range_plot(ax, groups, methods, vehicles, cis=None, counts=None) -> int:
    """Mean / CI / range bars per method and vehicle count; returns the number of bars drawn.

    The x axis spans the vehicle counts run (so the "TO" counts, drawn inside the top of the axes,
    always sit over their bars); when nothing was drawn the caller puts a note in the axes instead.
    Every method that ran is in the legend: labelled at its first bar, whatever the team size, or as
    "(every run timed out)" when it has none.
    """
    width = 0.8 / max(1, len(methods))
    drawn = 0
    for i, m in enumerate(methods):
        labelled = False
        for n in vehicles:
            x = n + (i - (len(methods) - 1) / 2) * width
            v = np.asarray(groups.get((m, n), []), float)
            if counts is not None and counts.get((m, n)):
                ax.text(x, 0.98, f"{counts[(m, n)]} TO", transform=ax.get_xaxis_transform(), ha="center",
                        va="top", fontsize=7, color=_COLOR.get(m, "k"))
            if v.size == 0:
                continue
            c = _COLOR.get(m, "k")
            ax.vlines(x, v.min(), v.max(), color=c, lw=1)
            if cis is not None and np.isfinite(cis[(m, n)]).all():
                ax.vlines(x, *cis[(m, n)], color=c, lw=5, alpha=0.5)
            ax.plot([x], [v.mean()], "o", color=c, label=None if labelled else _LABEL.get(m, m))
            labelled = True
            drawn += 1
        if not labelled:  # every run of the method timed out: still in the legend, and said so
            ax.plot([], [], "o", color=_COLOR.get(m, "k"), label=f"{_LABEL.get(m, m)} (every run timed out)")
    ax.set_xticks(vehicles)
    ax.set_xlim(min(vehicles) - 0.6, max(vehicles) + 0.6)
    ax.set_xlabel("vehicles")
    return drawn


def _note(ax, text):
    """A message in place of data on an axis that would otherwise be empty."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9, wrap=True,
            bbox={"facecolor": "0.95", "edgecolor": "0.6"})


def figures(out, rows, chans, scen, methods, vehicles, speed, times, fracs, cis, tos,
             map_figures="named") -> list[str]:
    """Figures 3 and 4 and the per-map channel figures; returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    cov = _coverage(out, scen, vehicles, speed)
    fig, ax = plt.subplots(figsize=(7, 4))
    drawn = _range_plot(ax, times, methods, vehicles, cis, tos)
    for model, style in (("moves", "k--"), ("waypoints", "k:")):
        if cov.get(model):
            ns = sorted(cov[model])
            ax.plot(ns, [cov[model][n] for n in ns], style, lw=1, marker="." if len(ns) == 1 else None,
                    label=f"full lawnmower ({model})")
    if not drawn:
        _note(ax, f"no mission ended before the time limit ({len(rows)} runs, all timed out):\n"
                  "no mission times to show")
    ax.set_ylabel("mission time (s)")
    ax.set_title("Mission times: mean, 95% CI, range (timeouts left out, counted as 'TO')", fontsize=9)
    _legend(ax)
    figs += _save(fig, out, "fig3_mission_times")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    if not _range_plot(ax, fracs, methods, vehicles, None, tos):
        _note(ax, f"no run found a channel ({len(rows)} runs): no time on a channel to show")
        ax.set_yticks([])
    ax.set_ylabel("time on final channel / survey time")
    ax.set_title("Time on the final channel path: mean and range (timeouts left out)", fontsize=9)
    _legend(ax)
    figs += _save(fig, out, "fig4_time_on_channel")
    plt.close(fig)
    figs += _channel_figures(out, scen, methods, rows, chans, plt, map_figures)
    return figs


#: ``write_report(map_figures=...)``, ``channel-bench --map-figures``.
MAP_FIGURES = ("named", "all", "none")


_UNSAFE = str.maketrans({c: "-" for c in '<>:"/\\|?* '})  # what Windows refuses in a file name, and spaces


def file_stem(name: str) -> str:
    """``name`` with every character a Windows file name cannot hold as ``-`` (``random:1000`` ->
    ``random-1000``)."""
    return str(name).translate(_UNSAFE)


def _channel_figures(out, scen, methods, rows, chans, plt, map_figures="named") -> list[str]:
    from baselines.execute import scenario_map
    from channel_env import make_scenario

    names = []
    for s in scen:
        seeded_random = str(s).strip().partition(":")[0] == "random"
        if _is_random(s) or map_figures == "none" or (seeded_random and map_figures != "all"):
            continue
        try:
            b = scenario_map(s)
            b = make_scenario(b) if isinstance(b, str) else b
        except (OSError, ValueError):
            continue
        fig, axes = plt.subplots(1, len(methods), figsize=(2.6 * len(methods), 3.6), squeeze=False)
        truth = b.true_channel()
        for ax, m in zip(axes[0], methods):
            im = ax.imshow(b.depth_ft, cmap="Blues", vmin=0, vmax=30, origin="upper")
            ax.contour(b.deep_mask().astype(float), levels=[0.5], colors="k", linewidths=0.5)
            if truth:
                tr = np.asarray(truth)
                ax.plot(tr[:, 1], tr[:, 0], "w--", lw=1)
            for r in rows:
                if r["scenario"] != s or r["policy"] != m:
                    continue
                rec = chans.get((s, m, r["vehicles"], r["run"]))
                if rec and rec["channel"]:
                    c = np.asarray(rec["channel"])
                    ax.plot(c[:, 1], c[:, 0], "-", lw=1.2, alpha=0.7,
                            color="tab:red" if not r["valid"] else _vcolor(plt, r["vehicles"]))
            ax.set_title(_LABEL.get(m, m), fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
        handles = [plt.Line2D([], [], color=_vcolor(plt, n), label=f"{n} vehicle{'s' * (n > 1)}")
                   for n in sorted({r["vehicles"] for r in rows if r["scenario"] == s})]
        handles += [plt.Line2D([], [], color="tab:red", label="not valid"),
                    plt.Line2D([], [], color="w", ls="--", label="shortest true channel")]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, facecolor="0.8")
        fig.colorbar(im, ax=axes[0].tolist(), label="true depth (ft)", shrink=0.8, pad=0.02)
        fig.suptitle(f"{s}: found channels over the true depths (deep cells outlined)", fontsize=9)
        names += _save(fig, out, f"channels_{file_stem(os.path.splitext(os.path.basename(s))[0])}")  # a file: its stem
        plt.close(fig)
    return names


def _vcolor(plt, n):
    return plt.cm.viridis(min(1.0, (int(n) - 1) / 3.5))
