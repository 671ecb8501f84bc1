"""The benchmark report: :func:`write_report` turns an output folder into ``report.md`` and figures.

Reads ``results.csv``, ``channels.jsonl``, ``config.json`` and ``profile.json`` (when present) of a
``--out`` folder and writes, next to them:

* ``report.md``: Table I of the paper side by side with ours (missions timed out per method and
  vehicle count); a summary per method and vehicle count (mean mission time with a bootstrap 95 %
  confidence interval of the mean, range, time on the channel, mission time / ``lower_bound_s``, /
  ``bound_s`` and / ``oracle_s`` (:mod:`baselines.bounds`; computed here for older ``results.csv``,
  cached in ``bounds.json``));
  speed (wall time per run measured on the machine and load recorded in ``config.json``, no
  extrapolation to other protocols; the per-component profile); notes on where the reproduction differs.
* ``fig3_mission_times.{png,svg}``: mean (marker), bootstrap 95 % CI (thick bar) and range (thin bar)
  of the mission times, timeouts left out and counted above each bar, with the full-coverage lawnmower
  time (:func:`channel_env.coverage.lawnmower_time_s`, cached in ``coverage.json``).
* ``fig4_time_on_channel.{png,svg}``: time on the final channel path / total survey time.
* ``channels_<scenario>.{png,svg}``: the found channels drawn over the true depths (colour bar in ft),
  a panel per method; for the built-in named maps, for seeded random maps too with ``map_figures="all"``
  (``channel-bench --map-figures all``); ``:`` and other characters Windows refuses become ``-``.

A figure with nothing to show (every run timed out, no channel found) says so in its axes.
* ``channels.geojson``: a FeatureCollection of one LineString (lon/lat through the map's datum) per
  run that found a channel.

With ``compare`` (``channel-bench --compare DIR``, recorded in ``config.json``): a section with Table I
and the mean mission times of this run beside those of the benchmark folder ``DIR`` (e.g. the
default-settings run beside a ``--faithful`` one), with the paired mean difference over the runs
that finished in both.

Bootstrap: 2000 resamples from ``np.random.default_rng(seed)`` (the benchmark's ``--seed``).
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from baselines.bounds import fill_rows
from baselines.execute import ResultStore
from baselines.protocol import METHODS
from baselines.report_compare import LABEL as _LABEL
from baselines.report_compare import PAPER_TABLE1, compare_lines, settings_lines
from baselines.report_compare import fmt_value as _f

_COLOR = {"lawnmower": "tab:gray", "ucb": "tab:orange", "mvi": "tab:green", "pbacs": "tab:blue",
          "pursuit": "tab:red"}
N_BOOT = 2000

NOTES = """\
* **Scenarios.** The paper's ten grids are not public. `paper-1` ... `paper-10` are our own designs in
  their spirit (six shapes: straight, diagonal with a decoy, twin, dead end, fork, one strong bend; plus
  the mirror images of the four asymmetric ones), 25 x 38 cells of 20 m, tilted; see
  `channel_env.maps.paper`. Every channel is slightly oblique, so no lawnmower lane runs down a
  channel from its start: the paper's "lawnmower is fastest when a start aligns with a straight
  channel" outliers are designed out; the aligned variants `paper-K-aligned` (`channel-bench
  --aligned`) put them back.
* **Estimator.** The default is `exact_gp`: the GP that the paper's Fast GPR approximates (same kernel,
  noise and zero prior mean), computed exactly. Fast GPR (`--env estimator=fast_gpr`) thins within
  half a cell of frozen cells by default (the field code's 5 m on its 10 m cells); with the authors'
  literal 5 m on these 20 m cells (`estimator_options={"thin_radius_m": 5}`) it finds no channel
  (`docs/estimators.md` measures why); its bagged, "skewed" variance also changes the policies' choices. Fast GPR's schedule: one full
  estimate per consensus round (40 s) by default; `estimator_options={"schedule": "field"}` is the
  field code's one subset a second.
* **Time limit and lawnmower.** The paper's 8000 s limit is one vehicle's full lawnmower estimated by
  straight waypoint legs (our `waypoints` model gives about 7900 s); with the heading-constrained moves
  the lawnmower policy's full single-vehicle pass takes longer (9953 s on the paper fields; the `moves`
  line in Figure 3 is the policy's own time), so a 1-vehicle lawnmower can time out here where the
  paper's did not. With waypoint moves (`move_model="waypoint"`, the `--faithful` lawnmower and PBACS:
  in-place turns at `turn_rate_dps`) the pass takes 8108 s.
* **Settings.** The Settings line above names each policy's move model and the options that tell the
  paper's forms apart (`docs/faithful.md`): PBACS's `follow` (`paper` = Algorithm 1's path following)
  and `tie_break`, the MDPs' `var_scale` (`auto` = the paper's balance for the estimator).
* **Seeds.** Runs are paired: run r of a scenario and vehicle count has the same seed for every method.
  The paper's single lawnmower run is deterministic up to sensor noise.
* **Figures 3 and 4.** The paper gives them as plots only (no numbers in its text), so they can be
  compared by shape, not value.
"""


def _is_random(name) -> bool:
    return str(name).strip() == "random"


def _order(names):
    return [m for m in METHODS if m in names] + sorted(set(names) - set(METHODS))


def bootstrap_ci(x, rng: np.random.Generator, n_boot: int = N_BOOT) -> tuple[float, float]:
    """Percentile bootstrap 95 % CI of the mean; NaNs when fewer than 2 values."""
    x = np.asarray(x, float)
    if x.size < 2:
        return (math.nan, math.nan)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def _span(a, b) -> str:
    return "–" if not (math.isfinite(a) and math.isfinite(b)) else f"{a:.0f}–{b:.0f}"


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


def _mean_ratio(rows, col):
    """Mean of ``mission_time_s / col`` over the rows where ``col`` is known (None when none is)."""
    r = [x["mission_time_s"] / x[col] for x in rows if math.isfinite(x.get(col, math.nan)) and x[col] > 0]
    return float(np.mean(r)) if r else None


def write_report(out, compare=None, map_figures: str = "named") -> str:
    """Write the report files into ``out``; returns the path of ``report.md``.

    ``compare``: another benchmark folder to set beside this one (default: ``config.json``'s).
    ``map_figures``: the per-map ``channels_<scenario>`` figures for the built-in named maps
    (``"named"``, default), also for every seeded random map (``"all"``: a PNG and an SVG each, ~0.25 MB
    a map), or none (``"none"``)."""
    if map_figures not in MAP_FIGURES:
        raise ValueError(f"map_figures must be one of {MAP_FIGURES}, got {map_figures!r}")
    out = os.fspath(out)
    rows, chans, cfg = _load(out)
    rows = fill_rows(rows, cfg, os.path.join(out, "bounds.json"))  # rows written before bound_s / oracle_s
    env_cfg = cfg.get("env_config", {})
    rng = np.random.default_rng(int(cfg.get("seed", 0)))
    methods = _order({r["policy"] for r in rows})
    vehicles = sorted({r["vehicles"] for r in rows})
    scen = list(dict.fromkeys(r["scenario"] for r in rows))
    by = {}
    for r in rows:
        by.setdefault((r["policy"], r["vehicles"]), []).append(r)
    est = env_cfg.get("estimator", "?")
    md = ["# Channel-finding benchmark", ""]
    md += _header_lines(rows, cfg, scen, methods, vehicles)
    md += _table1_lines(by, methods, vehicles, est)
    summary, stats = _summary_lines(by, methods, vehicles, rng)
    md += summary
    md += _compare_section(out, cfg, compare, rows, methods, vehicles)
    figs = _figures(out, rows, chans, scen, methods, vehicles, float(env_cfg.get("speed_mps", 2.4)), *stats,
                    map_figures=map_figures) if rows else []
    _geojson(out, rows, chans)
    md += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs if f.endswith(".png")]
    md += ["", "Found channels as GeoJSON (lon/lat): `channels.geojson`.", ""]
    md += _speed(out, rows, cfg)
    md += ["## Where this reproduction differs from the paper", "", NOTES]
    path = os.path.join(out, "report.md")
    with open(path, "w") as f:
        f.write("\n".join(md) + "\n")
    return path


def _load(out) -> tuple[list, dict, dict]:
    """``(rows, channels, config)`` of a benchmark folder (config ``{}`` when it has none)."""
    store = ResultStore(out)
    cfg = {}
    if os.path.exists(os.path.join(out, "config.json")):
        with open(os.path.join(out, "config.json")) as f:
            cfg = json.load(f)
    return store.read_rows(), store.read_channels(), cfg


def _run_text(cfg, scen, methods, vehicles) -> str:
    """What ran: ``protocol `quick``` for a protocol's own run list, else a custom run with its lists."""
    proto = cfg.get("protocol", "?")
    if not cfg.get("custom"):
        return f"protocol `{proto}`"
    runs = cfg.get("runs")
    return (f"custom run (the `{proto}` protocol's env options; scenarios {', '.join(scen) or '–'}; policies "
            f"{', '.join(methods) or '–'}; vehicles {', '.join(map(str, vehicles)) or '–'}"
            + (f"; {runs} run{'s' * (runs != 1)} each" if runs else "") + ")")


def _header_lines(rows, cfg, scen, methods, vehicles) -> list[str]:
    """The estimator, settings and run lines at the top of the report."""
    env_cfg = cfg.get("env_config", {})
    est = env_cfg.get("estimator", "?")
    est_opts = env_cfg.get("estimator_options") or {}
    est_text = f"`{est}`" + (f" with options `{json.dumps(est_opts, sort_keys=True)}`" if est_opts else
                             " (its defaults)")
    fusion = env_cfg.get("fusion")
    if not fusion:
        try:
            from channel_env.onboard.estimators import estimator_class

            fusion = f"`{estimator_class(est).default_fusion}` (the estimator's default)"
        except (KeyError, ValueError):
            fusion = "the estimator's default"
    else:
        fusion = f"`{fusion}`"
    md = [f"**Estimator: {est_text}; fusion: {fusion}.** Every table and figure below comes from these "
          "settings.", ""]
    md += settings_lines(cfg)
    md.append(f"{len(rows)} runs; {_run_text(cfg, scen, methods, vehicles)}; seed {cfg.get('seed', '?')}; "
              f"estimator `{est}`; time limit {env_cfg.get('max_time_s', '?')} s; "
              f"env options `{json.dumps(cfg.get('env', {}))}`; commit `{cfg.get('git_commit') or '?'}`.")
    md.append(f"Scenarios: {', '.join(scen) or '–'}.")
    return md


def _table1_lines(by, methods, vehicles, est) -> list[str]:
    """Table I, the paper's counts beside ours, one column pair per method that ran."""
    md = ["", f"## Table I: missions that timed out (paper / ours, estimator `{est}`)", ""]
    md.append("| vehicles | " + " | ".join(f"{_LABEL.get(m, m)}: paper | {_LABEL.get(m, m)}: ours"
                                          for m in methods) + " |")
    md.append("|---" * (1 + 2 * len(methods)) + "|")
    for n in sorted(set(vehicles) | set(PAPER_TABLE1)):
        cells = []
        for m in methods:
            g = by.get((m, n), [])
            cells += [PAPER_TABLE1.get(n, {}).get(m, "–"),
                      f"{sum(r['timed_out'] for r in g)}/{len(g)}" if g else "–"]
        md.append(f"| {n} | " + " | ".join(cells) + " |")
    md += ["", "The paper's counts are over its 10 scenarios (1 lawnmower, 5 of each other method per "
           "scenario); ours are over the scenarios and runs listed above.", ""]
    return md


def _summary_lines(by, methods, vehicles, rng) -> tuple[list[str], tuple]:
    """The mission-time table; returns it and ``(times, fracs, cis, tos)`` per (method, vehicles)."""
    md = ["## Mission times and efficiency", "",
           "Mission times exclude timed-out runs (as the paper's figures). CI: bootstrap 95 % of the mean. "
           "Bounds (mean of each run's ratio): `lower_bound_s` = shortest true channel length / (vehicles x "
           "speed); `bound_s` = no team finishes earlier (also the shortest route to a goal-edge channel cell, "
           "rounded up to a map epoch); `oracle_s` = a team that knows the truth finishes by then "
           "(docs/method.md, \"Bounds\").", "",
           "| method | vehicles | runs | timed out | found valid | mean time (s) | 95 % CI | range | "
           "time on channel | time / lower_bound_s | time / bound_s | time / oracle_s | wall s / run |",
           "|---" * 13 + "|"]
    times, fracs, cis, tos = {}, {}, {}, {}
    for m in methods:
        for n in vehicles:
            g = by.get((m, n), [])
            if not g:
                continue
            ok = [r for r in g if not r["timed_out"]]
            t = [r["mission_time_s"] for r in ok]
            times[(m, n)] = t
            fracs[(m, n)] = [r["time_on_channel_frac"] for r in ok]
            cis[(m, n)] = np.array(bootstrap_ci(t, rng))
            tos[(m, n)] = len(g) - len(ok)
            ratio = [r["mission_time_s"] / r["lower_bound_s"] for r in ok
                     if math.isfinite(r["lower_bound_s"]) and r["lower_bound_s"] > 0]
            ratios = [_mean_ratio(ok, c) for c in ("bound_s", "oracle_s")]
            mean_t = float(np.mean(t)) if t else math.nan
            ci = cis[(m, n)]
            md.append(f"| {_LABEL.get(m, m)} | {n} | {len(g)} | {tos[(m, n)]} | "
                      f"{sum(r['found'] and r['valid'] for r in g)}/{sum(r['found'] for r in g)} | "
                      f"{_f(mean_t)} | {_span(*ci)} | {_span(min(t), max(t)) if t else '–'} | "
                      f"{_f(float(np.mean(fracs[(m, n)])) if t else None, '{:.1%}')} | "
                      f"{_f(float(np.mean(ratio)) if ratio else None, '{:.1f}')} | "
                      + " | ".join("n/a" if x is None else f"{x:.2f}" for x in ratios) + " | "
                      f"{_f(float(np.mean([r['wall_s'] for r in g])), '{:.1f}')} |")
    return md, (times, fracs, cis, tos)


def _compare_section(out, cfg, compare, rows, methods, vehicles) -> list[str]:
    """The ``--compare`` section (empty without a folder to compare with)."""
    if compare is None and cfg.get("compare"):
        compare = os.path.join(out, cfg["compare"])  # recorded relative to the folder
        if not os.path.isdir(compare) and os.path.isdir(cfg["compare"]):
            compare = cfg["compare"]
    if not compare:
        return []
    if not os.path.isfile(os.path.join(compare, "results.csv")):
        raise ValueError(f"compare folder {compare!r} has no results.csv")
    return [""] + compare_lines(out, compare, rows, methods, vehicles)


def _figures(out, rows, chans, scen, methods, vehicles, speed, times, fracs, cis, tos,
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


def _geojson(out, rows, chans):
    feats = []
    for r in rows:
        rec = chans.get((r["scenario"], r["policy"], r["vehicles"], r["run"]))
        if not rec or len(rec.get("lonlat", [])) < 1:
            continue
        coords = rec["lonlat"] if len(rec["lonlat"]) > 1 else rec["lonlat"] * 2
        props = {k: r[k] for k in ("scenario", "policy", "vehicles", "run", "seed", "valid", "mission_time_s")}
        feats.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords},
                      "properties": props})
    with open(os.path.join(out, "channels.geojson"), "w") as f:
        json.dump({"type": "FeatureCollection", "features": feats}, f)


def _workers(cfg) -> str:
    if cfg.get("dask_scheduler"):
        return f"a Dask cluster at {cfg['dask_scheduler']}"
    w = cfg.get("workers")
    return f"{w} worker process{'es' if w != 1 else ''}" if w else "workers not recorded"


def _speed(out, rows, cfg) -> list[str]:
    md = ["## Speed", ""]
    if rows:
        w = np.array([r["wall_s"] for r in rows])
        md.append(f"Wall time per run: mean {w.mean():.1f} s, median {np.median(w):.1f} s, max {w.max():.1f} s; "
                  f"{w.sum() / 60:.1f} CPU-minutes in all (workers: {cfg.get('workers', '?')}).")
        by = {}
        for r in rows:
            by.setdefault(r["policy"], []).append(r["wall_s"])
        md.append("Per method, mean wall s / run: " + ", ".join(
            f"{_LABEL.get(m, m)} {np.mean(by[m]):.1f}" for m in _order(by)) + ".")
        md.append(f"Measured on {cfg.get('platform', 'an unrecorded machine')}, {cfg.get('cores', '?')} cores, "
                  f"{_workers(cfg)}, load average {_f(cfg.get('load_avg_at_start'), '{:.1f}')} when the run "
                  "started (wall times grow with the load of a shared machine). Times of other protocols "
                  "are not extrapolated from these: their mix of methods, vehicle counts and mission "
                  "lengths differs; run them to time them.")
    path = os.path.join(out, "profile.json")
    if os.path.exists(path):
        with open(path) as f:
            p = json.load(f)
        md += ["", f"Profile of one run `{tuple(p['key'])}` (cProfile, {p['wall_s_profiled']:.1f} s profiled; "
               "library time charged to the calling component):", "",
               "| component | seconds | share |", "|---|---|---|"]
        md += [f"| {c} | {s:.2f} | {p['fraction'][c]:.0%} |" for c, s in p["seconds"].items()]
    md.append("")
    return md
