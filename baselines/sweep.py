"""Fault sweeps for ``channel-bench --sweep``: the run list repeated over values of one env option.

``channel-bench --sweep KEY V1 V2 ...`` runs the benchmark's run list once per value of the env
option ``KEY`` (each value parsed like ``--env`` values: numbers, ``None``, JSON), into
``<out>/<KEY>=<value>/`` (a normal benchmark folder with its own ``config.json`` and ``report.md``,
resumable), then writes ``<out>/sweep.md``, ``<out>/sweep.csv`` and one figure per swept key
(``sweep_<KEY>.{png,svg}``: success rate and mean mission time against the value, a line per method).
``--sweep`` may be given several times: each sweep varies its key alone, the others stay at the
``--env`` / default values. A value that leaves the configuration as it is without it (``drop_prob
0``, ``comms_range_m 5000``, ``vehicle_failures None`` at the defaults) runs once, in
``<out>/baseline/``, shared by every sweep.

``--sweep faults`` is the fault preset (docs/faults.md): every method (lawnmower, ucb, mvi, pbacs) with 3
vehicles on :data:`FAULT_SCENARIOS` and the sweeps of :data:`FAULT_SWEEPS` (message drop 0-50 %,
comms range 50 m to the whole field, the failure time of ``usv_1``); ``--scenarios``, ``--runs``,
``--policies`` and ``--vehicles`` replace its lists.

Success = the mission ended with a channel that is valid in the ground truth. Mean mission time is
over every run (a run that timed out counts at ``max_time_s``), so a method that fails more shows a
longer time.

:func:`run_sweeps` runs them (the ``--sweep`` path of ``channel-bench``).
"""

from __future__ import annotations

import csv
import json
import math
import os

from baselines.protocol import METHODS, parse_value

FAULT_SCENARIOS = ("paper-1", "paper-4", "paper-6")
FAULT_VEHICLES = (3,)
#: (key, values): the fault figures of docs/faults.md
FAULT_SWEEPS = (
    ("drop_prob", (0.0, 0.1, 0.3, 0.5)),
    ("comms_range_m", (50.0, 200.0, 1000.0, 5000.0)),  # 5000 m covers every paper field (the default)
    ("vehicle_failures", (None, {"usv_1": 300.0}, {"usv_1": 900.0}, {"usv_1": 1800.0})),
)


def parse_sweeps(items) -> list[tuple[str, list]]:
    """``[["drop_prob", "0", "0.1"], ...]`` (argparse's ``append`` of ``nargs="+"``) -> [(key, values)]."""
    out = []
    for item in items or ():
        item = list(item)
        if item == ["faults"]:
            out.extend((k, list(v)) for k, v in FAULT_SWEEPS)
            continue
        if len(item) < 2:
            raise ValueError(f"--sweep needs a key and at least one value (or the preset 'faults'), got {item}")
        key, values = item[0], [parse_value(v) for v in item[1:]]
        if key in ("scenario", "n_vehicles"):
            raise ValueError(f"--sweep {key} is set by the run list; use --scenarios / --vehicles")
        out.append((key, values))
    from channel_env.config import make_config

    for key, values in out:
        for v in values:
            try:
                make_config({key: v})
            except ValueError as e:
                raise ValueError(f"--sweep {key}: value {v!r}: {e}") from None
    return out


def label(value) -> str:
    """A folder-safe, readable label of one swept value."""
    if value is None:
        return "none"
    if isinstance(value, dict):
        return "+".join(f"{k}@{_num(v)}" for k, v in value.items()) or "none"
    if isinstance(value, (list, tuple)):
        return "_".join(label(v) for v in value) or "none"
    if isinstance(value, (int, float)):
        return _num(value)
    from baselines.report import file_stem

    return file_stem(str(value).replace("/", "_"))  # no ':' or other character Windows refuses


def _num(v) -> str:
    f = float(v)
    return str(int(f)) if f == int(f) else f"{f:g}"


def is_baseline(env: dict, key, value) -> bool:
    """True when setting ``key`` to ``value`` gives the same configuration as ``env`` alone."""
    from channel_env.config import make_config

    return make_config({**env, key: value}).to_dict() == make_config(env).to_dict()


def folder(out, key, value, env: dict | None = None) -> str:
    """The value's benchmark folder (``baseline`` when it changes nothing, given the base ``env``)."""
    if env is not None and is_baseline(env, key, value):
        return os.path.join(out, "baseline")
    return os.path.join(out, f"{key}={label(value)}")


def summarize(out, sweeps, env: dict | None = None) -> list[dict]:
    """One row per (key, value, method, vehicles): runs, successes, timeouts, mean times."""
    from baselines.execute import ResultStore

    rows = []
    for key, values in sweeps:
        for v in values:
            d = folder(out, key, v, env)
            if not os.path.exists(os.path.join(d, "results.csv")):
                continue
            max_t = _max_time(d)
            groups = {}
            for r in ResultStore(d).read_rows():
                groups.setdefault((r["policy"], r["vehicles"]), []).append(r)
            for (pol, n), g in sorted(groups.items(), key=lambda x: (_m(x[0][0]), x[0][1])):
                ok = [r for r in g if r["found"] and r["valid"]]
                times = [r["mission_time_s"] if not r["timed_out"] else max_t for r in g]
                rows.append({"key": key, "value": label(v), "policy": pol, "vehicles": n, "runs": len(g),
                             "success": len(ok), "success_rate": len(ok) / len(g),
                             "false_channels": sum(r["found"] and not r["valid"] for r in g),
                             "timed_out": sum(bool(r["timed_out"]) for r in g),
                             "mean_time_s": sum(times) / len(times),
                             "mean_time_success_s": (sum(r["mission_time_s"] for r in ok) / len(ok)) if ok else math.nan,
                             "wall_s": sum(r["wall_s"] for r in g)})
    return rows


def _m(p):
    return METHODS.index(p) if p in METHODS else len(METHODS)


def _max_time(d) -> float:
    with open(os.path.join(d, "config.json")) as f:
        return float(json.load(f)["env_config"]["max_time_s"])


def write_sweep_report(out, sweeps, base_env: dict, command: str, wall_s: float | None = None) -> str:
    rows = summarize(out, sweeps, base_env)
    with open(os.path.join(out, "sweep.csv"), "w", newline="") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    lines = ["# Fault sweep", "", f"Command: `{command}`", ""]
    if wall_s is not None:
        lines += [f"Wall time of this invocation: {wall_s:.0f} s.", ""]
    first = next((folder(out, k, v, base_env) for k, vs in sweeps for v in vs
                  if os.path.exists(os.path.join(folder(out, k, v, base_env), "config.json"))), None)
    if first:
        with open(os.path.join(first, "config.json")) as f:
            cfg = json.load(f)
        lines += [f"Scenarios {', '.join(cfg['scenarios'])}; vehicles {cfg['vehicles']}; runs per method "
                  f"{cfg['runs_per_policy']}; seed {cfg['seed']}; git {cfg.get('git_commit')}"
                  f"{' (dirty)' if cfg.get('git_dirty') else ''}.",
                  f"Env options besides the swept one: `{json.dumps(base_env) if base_env else 'defaults'}` "
                  "(every value: each folder's config.json, `env_config`).", ""]
    lines += ["Success = a channel valid in the ground truth; mean time over all runs, a timed-out run at "
              "max_time_s; 'mean time (found)' over the successful runs only.", ""]
    figs = []
    for key, values in sweeps:
        sub = [r for r in rows if r["key"] == key]
        lines += [f"## {key}", "", "| value | method | vehicles | success | false | timed out | mean time (s) | "
                  "mean time, found (s) |", "|---|---|---|---|---|---|---|---|"]
        for r in sub:
            found_t = r["mean_time_success_s"]
            found_t = "-" if math.isnan(found_t) else f"{found_t:.0f}"
            lines.append(f"| {r['value']} | {r['policy']} | {r['vehicles']} | {r['success']}/{r['runs']} "
                         f"| {r['false_channels']} | {r['timed_out']} | {r['mean_time_s']:.0f} | {found_t} |")
        lines.append("")
        if sub:
            figs += _figure(out, key, [label(v) for v in values], sub)
            lines += [f"![{key}](sweep_{key}.png)", ""]
    path = os.path.join(out, "sweep.md")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


def _figure(out, key, labels, rows) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    x = {lab: i for i, lab in enumerate(labels)}
    for (pol, n) in dict.fromkeys((r["policy"], r["vehicles"]) for r in rows):
        g = [r for r in rows if r["policy"] == pol and r["vehicles"] == n and r["value"] in x]
        g.sort(key=lambda r: x[r["value"]])
        xs = [x[r["value"]] for r in g]
        a1.plot(xs, [100 * r["success_rate"] for r in g], "o-", label=f"{pol} ({n})")
        a2.plot(xs, [r["mean_time_s"] for r in g], "o-", label=f"{pol} ({n})")
    for a, yl in ((a1, "success rate (%)"), (a2, "mean mission time (s)")):
        a.set_xticks(range(len(labels)), labels, rotation=20, fontsize=8)
        a.set_xlabel(key)
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
    a1.set_ylim(-5, 105)
    a1.legend(fontsize=8)
    fig.tight_layout()
    paths = []
    for ext in ("png", "svg"):
        p = os.path.join(out, f"sweep_{key}.{ext}")
        fig.savefig(p, dpi=120)
        paths.append(p)
    plt.close(fig)
    return paths


def run_sweeps(args, argv, out, env, runs, sweeps, options=None) -> int:
    """Each value of each sweep into ``out/KEY=VALUE`` (resumable), then ``out/sweep.md``; every value runs
    under the same ``--settings``/``--faithful`` and ``--option`` values as a plain run (``channel-bench
    --sweep``; ``args`` its parsed arguments)."""
    import shlex
    import sys
    import time

    from baselines.benchmark import resume_command, write_config
    from baselines.execute import execute
    from baselines.report import write_report

    t0 = time.perf_counter()
    failed = 0
    n_total = len({folder(out, k, v, env) for k, vs in sweeps for v in vs}) * len(runs)
    print(f"sweep: {n_total} runs ({len(runs)} per value; values that change nothing share baseline/) -> {out}",
          flush=True)
    done = set()
    for key, values in sweeps:
        for v in values:
            sub = folder(out, key, v, env)
            if sub in done:
                continue
            done.add(sub)
            os.makedirs(sub, exist_ok=True)
            env_v = env if sub.endswith(os.sep + "baseline") else {**env, key: v}
            err = write_config(sub, args, env_v, runs, options)
            if err:
                print(f"channel-bench: error: {err}", file=sys.stderr)
                return 2
            print(f"{key}={v!r}: {len(runs)} runs -> {sub}", flush=True)
            try:
                res = execute(runs, env_v, sub, workers=args.workers, dask_scheduler=args.dask_scheduler,
                              progress=not args.no_progress, settings=args.settings, options=options)
            except KeyboardInterrupt:
                print(f"\ninterrupted: finished runs are saved in {out}; to resume, run\n  "
                      f"{resume_command(argv, out)}", file=sys.stderr)
                return 130
            failed += res["failed"]
            write_report(sub, map_figures=args.map_figures)
    cmd = shlex.join(["channel-bench", *argv])
    report = write_sweep_report(out, sweeps, env, cmd, time.perf_counter() - t0)
    with open(report) as f:
        print(f.read())
    print(f"sweep report: {report}")
    return 1 if failed else 0
