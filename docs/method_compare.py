"""Pursuit against PBACS (or one version against another) from benchmarks' ``results.csv``: paired mean
times, time / bound, timeouts, false channels.

Usage (repository root)::

    python docs/method_compare.py docs/results/method-paper-v3/results.csv [more.csv ...]
    python docs/method_compare.py --before docs/results/method-paper-all/results.csv \\
        docs/results/method-paper-v3/results.csv          # pursuit before / after, paired runs
    python docs/method_compare.py --summary docs/results/method-v3-*/results.csv   # one row per file

Default: for each file and team size, over the runs both methods finished (paired by scenario and
run), the runs, each method's mean mission time over the runs where the map has a true channel
(``bound_s`` finite; timed-out runs count at the time limit, unlike the benchmark's report which leaves
them out), the change, mean time / ``bound_s`` (:mod:`baselines.bounds`), timeouts on maps with a
channel, false channels (a channel declared that is not valid in the truth) and runs on maps without
any true channel (where a timeout is the right answer). ``--before OLD`` pairs ``--policy``'s runs
(default pursuit) of OLD and of each file by scenario, team size, run and seed. ``--summary``: that
policy's row per file and team size (mean time, time / ``bound_s``, time / ``oracle_s``, timeouts,
false channels).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections import defaultdict


def _rows(path: str) -> list[dict]:
    """Typed rows of a benchmark folder's ``results.csv``, ``bound_s`` / ``oracle_s`` filled where an
    older file lacks them (:func:`baselines.bounds.fill_rows`, cached in the folder's ``bounds.json``)."""
    from baselines.bounds import fill_rows
    from baselines.execute import ResultStore

    folder = os.path.dirname(os.path.abspath(path))
    cfg_path = os.path.join(folder, "config.json")
    cfg = json.load(open(cfg_path)) if os.path.exists(cfg_path) else {}
    return fill_rows(ResultStore(folder).read_rows(), cfg, os.path.join(folder, "bounds.json"))


def stats(rs: list[dict]) -> dict:
    ok = [r for r in rs if math.isfinite(r["bound_s"])]
    t = [r["mission_time_s"] for r in ok]
    return {"n": len(rs), "mean": sum(t) / max(len(t), 1),
            "ratio": sum(r["mission_time_s"] / r["bound_s"] for r in ok) / max(len(ok), 1),
            "oracle": sum(r["mission_time_s"] / r["oracle_s"] for r in ok) / max(len(ok), 1),
            "timeouts": sum(bool(r["timed_out"]) for r in ok),
            "false": sum(bool(r["found"]) and not r["valid"] for r in rs),
            "no_channel": len(rs) - len(ok)}


def _paired(ra: list[dict], rb: list[dict], key) -> tuple[list, list]:
    both = {key(r) for r in ra} & {key(r) for r in rb}
    return [r for r in ra if key(r) in both], [r for r in rb if key(r) in both]


def table(path: str, a: str = "pbacs", b: str = "pursuit", before: str | None = None) -> list[str]:
    rows = _rows(path)
    if before is not None:  # one policy, an older folder against this one
        old = [dict(r, policy="before") for r in _rows(before) if r["policy"] == b]
        rows = old + [r for r in rows if r["policy"] == b]
        a, key = "before", (lambda r: (r["scenario"], r["run"], r["seed"]))
    else:
        key = lambda r: (r["scenario"], r["run"])  # noqa: E731
    by = defaultdict(list)
    for r in rows:
        by[(r["policy"], r["vehicles"])].append(r)
    out = [f"`{path}`" + (f" against `{before}`" if before else ""), "",
           f"| vehicles | runs | {a} mean (s) | {b} mean (s) | change | {a} time / bound_s | {b} time / bound_s | "
           f"timeouts {a} / {b} | false channels {a} / {b} | no-channel maps |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for n in sorted({k[1] for k in by}):
        ra, rb = _paired(by.get((a, n), []), by.get((b, n), []), key)
        if not ra or not rb:
            continue
        sa, sb = stats(ra), stats(rb)
        out.append(f"| {n} | {len(rb)} | {sa['mean']:.0f} | {sb['mean']:.0f} | "
                   f"{100 * (sb['mean'] - sa['mean']) / sa['mean']:+.0f} % | {sa['ratio']:.2f} | {sb['ratio']:.2f} | "
                   f"{sa['timeouts']} / {sb['timeouts']} | {sa['false']} / {sb['false']} | {sa['no_channel']} |")
    return out


def summary(paths: list[str], policy: str = "pursuit") -> list[str]:
    out = ["| results | vehicles | runs | mean (s) | time / bound_s | time / oracle_s | timeouts | false channels |",
           "|---|---|---|---|---|---|---|---|"]
    for p in paths:
        by = defaultdict(list)
        for r in _rows(p):
            if r["policy"] == policy:
                by[r["vehicles"]].append(r)
        for n in sorted(by):
            s = stats(by[n])
            out.append(f"| `{p}` | {n} | {s['n']} | {s['mean']:.0f} | {s['ratio']:.2f} | {s['oracle']:.2f} | "
                       f"{s['timeouts']} | {s['false']} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+", help="results.csv files")
    ap.add_argument("--before", help="an older results.csv: --policy's runs there against each file's")
    ap.add_argument("--policy", default="pursuit")
    ap.add_argument("--summary", action="store_true", help="one row per file and team size for --policy")
    args = ap.parse_args(argv)
    if args.summary:
        print("\n".join(summary(args.files, args.policy)))
        return 0
    for p in args.files:
        print("\n".join(table(p, b=args.policy, before=args.before)))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
