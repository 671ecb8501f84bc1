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
* the figures (:mod:`baselines.report_figures`): ``fig3_mission_times``, ``fig4_time_on_channel`` and the
  per-map ``channels_<scenario>`` (PNG and SVG), per ``map_figures``.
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
from baselines.report_figures import MAP_FIGURES, figures, file_stem  # noqa: F401  (file_stem: public here too)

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
  half a cell of frozen cells by default (the field code's 5 m on its 10 m cells) and combines its
  subsets without the authors' shrinkage toward 0 ft (`combine="informed"`, frozen cells its soundings
  contradict thawed: `thaw_sd=3`); with the authors' form and literal 5 m on these 20 m cells
  (`estimator_options={"combine": "mean", "thaw_sd": None, "thin_radius_m": 5}`) it finds no channel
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
    figs = figures(out, rows, chans, scen, methods, vehicles, float(env_cfg.get("speed_mps", 2.4)), *stats,
                   map_figures=map_figures) if rows else []
    _geojson(out, rows, chans)
    md += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs if f.endswith(".png")]
    md += ["", "Found channels as GeoJSON (lon/lat): `channels.geojson`."]
    drawn = sum(f.startswith("channels_") and f.endswith(".png") for f in figs)
    if rows and drawn < len(scen):
        md += ["", f"Per-map figures of the found channels: {drawn} of {len(scen)} maps drawn here "
                   f"(`--map-figures {map_figures}`); `channel-bench --report-only --out DIR --map-figures all` "
                   "draws one for every map."]
    md += [""]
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
