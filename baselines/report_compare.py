"""The report's settings line and its comparison with another run (``channel-bench --compare``).

:func:`settings_lines`: which form of each option ran (each policy's move model, PBACS's ``follow`` and
``tie_break``, the MDPs' ``var_scale``; ``docs/faithful.md``), and the rows copied with ``--reuse``.
:func:`compare_lines`: Table I (paper / there / here) and the mean mission times of this run beside
another benchmark folder's, with the paired mean difference over the runs that finished in both.
"""

from __future__ import annotations

import json
import os

import numpy as np

from baselines.execute import ResultStore

PAPER_TABLE1 = {1: {"lawnmower": "0/10", "ucb": "50/50", "mvi": "50/50", "pbacs": "13/50"},
                2: {"lawnmower": "0/10", "ucb": "12/50", "mvi": "5/50", "pbacs": "0/50"},
                3: {"lawnmower": "0/10", "ucb": "5/50", "mvi": "3/50", "pbacs": "0/50"},
                4: {"lawnmower": "0/10", "ucb": "6/50", "mvi": "6/50", "pbacs": "0/50"}}
LABEL = {"lawnmower": "Lawnmower", "ucb": "UCB", "mvi": "MVI", "pbacs": "PBACS", "pursuit": "Pursuit (ours)"}


def fmt_value(v, fmt="{:.0f}"):
    """A number for a table, "–" for None / NaN."""
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


#: The options that tell the compared forms apart, with their defaults (shown on the settings line).
_FORM_OPTIONS = {"pbacs": {"follow": "extended", "tie_break": "centre"}, "ucb": {"var_scale": "auto"},
                 "mvi": {"var_scale": "auto"}}


def _run_label(cfg) -> str:
    s = cfg.get("settings", "default")
    opts = cfg.get("options") or {}
    extra = [f"{p}.{k}={v}" for p, o in sorted(opts.items()) for k, v in sorted(o.items())]
    return s + (f" + {' '.join(extra)}" if extra else "")


def settings_lines(cfg) -> list[str]:
    """Which form of each option ran (move model, PBACS path following, MDP variance scale)."""
    per = cfg.get("policy_settings") or {}
    env_cfg = cfg.get("env_config") or {}
    parts = []
    for pol, (env, opts) in per.items():
        mm = env.get("move_model", env_cfg.get("move_model", "heading"))
        bits = [f"move_model={mm}"]
        if mm == "waypoint" or (isinstance(mm, list) and "waypoint" in mm):
            bits.append(f"turn_rate_dps={env.get('turn_rate_dps', env_cfg.get('turn_rate_dps', 45.0))}")
        if "observation" in env:   # "mask" for a scripted policy: no observation vector built (same missions)
            bits.append(f"observation={env['observation']}")
        forms = {**_FORM_OPTIONS.get(pol, {}), **opts}
        bits += [f"{k}={v}" for k, v in sorted(forms.items())]
        parts.append(f"{LABEL.get(pol, pol)}: {', '.join(bits)}")
    line = f"**Settings: `{_run_label(cfg)}`**" + (f" ({'; '.join(parts)})." if parts else
                                                    " (recorded before settings existed: the defaults of its commit).")
    out = [line, ""]
    reused = cfg.get("reused")
    if reused and reused.get("keys"):
        out += [f"{len(reused['keys'])} rows ({', '.join(reused.get('policies') or [])}) were copied from "
                f"`{reused['from']}` (`channel-bench --reuse`): those policies ran there with identical effective "
                f"settings and seeds (commits {', '.join(c[:10] for c in reused.get('source_commits', []))}).", ""]
    return out


def compare_lines(out, other, rows, methods, vehicles) -> list[str]:
    """Table I and mean times of this run beside ``other``'s (a benchmark folder)."""
    o_rows = ResultStore(other).read_rows()
    o_cfg = {}
    if os.path.exists(os.path.join(other, "config.json")):
        with open(os.path.join(other, "config.json")) as f:
            o_cfg = json.load(f)
    here_cfg = {}
    if os.path.exists(os.path.join(out, "config.json")):
        with open(os.path.join(out, "config.json")) as f:
            here_cfg = json.load(f)
    a, b = _run_label(o_cfg), _run_label(here_cfg)
    if a == b:
        a, b = f"{a} (there)", f"{b} (here)"
    rel = os.path.relpath(other, out)
    md = [f"## Beside `{rel}` (settings `{a}`; this run: `{b}`)", "",
          f"Both on the runs each folder holds ({len(o_rows)} there, {len(rows)} here); the same seeds pair "
          "the runs.", "", "Table I (missions timed out):", "",
          "| vehicles | " + " | ".join(f"{LABEL.get(m, m)}: paper | {a} | {b}" for m in methods) + " |",
          "|---" * (1 + 3 * len(methods)) + "|"]
    by_o, by_h = {}, {}
    for r in o_rows:
        by_o.setdefault((r["policy"], r["vehicles"]), []).append(r)
    for r in rows:
        by_h.setdefault((r["policy"], r["vehicles"]), []).append(r)
    for n in vehicles:
        cells = []
        for m in methods:
            go, gh = by_o.get((m, n), []), by_h.get((m, n), [])
            cells += [PAPER_TABLE1.get(n, {}).get(m, "–"),
                      f"{sum(r['timed_out'] for r in go)}/{len(go)}" if go else "–",
                      f"{sum(r['timed_out'] for r in gh)}/{len(gh)}" if gh else "–"]
        md.append(f"| {n} | " + " | ".join(cells) + " |")
    md += ["", "Mean mission times (s, timed-out runs left out; the paired difference is over the runs that "
           "finished in both):", "",
           f"| method | vehicles | {a}: mean (runs) | {b}: mean (runs) | paired {b} - {a} (pairs) |",
           "|---" * 5 + "|"]
    for m in methods:
        for n in vehicles:
            go, gh = by_o.get((m, n), []), by_h.get((m, n), [])
            if not go and not gh:
                continue
            to = [r["mission_time_s"] for r in go if not r["timed_out"]]
            th = [r["mission_time_s"] for r in gh if not r["timed_out"]]
            ko = {(r["scenario"], r["run"]): r["mission_time_s"] for r in go if not r["timed_out"]}
            d = [r["mission_time_s"] - ko[(r["scenario"], r["run"])] for r in gh
                 if not r["timed_out"] and (r["scenario"], r["run"]) in ko]
            md.append(f"| {LABEL.get(m, m)} | {n} | {fmt_value(float(np.mean(to)) if to else None)} ({len(to)}/{len(go)}) "
                      f"| {fmt_value(float(np.mean(th)) if th else None)} ({len(th)}/{len(gh)}) "
                      f"| {fmt_value(float(np.mean(d)) if d else None, '{:+.0f}')} ({len(d)}) |")
    return md + [""]
