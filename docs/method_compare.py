"""Pursuit against PBACS from a benchmark's ``results.csv``: paired mean times, timeouts, false channels.

Usage (repository root)::

    python docs/method_compare.py docs/results/method-paper-exact_gp/results.csv [more.csv ...]

For each file and team size, over the runs both methods finished (paired by scenario and run): runs,
mean mission time of each method over the runs where the map has a
true channel (``lower_bound_s`` finite; timed-out runs count at the time limit, unlike the benchmark's
report which leaves them out), the change of pursuit against PBACS, mean time / lower bound,
timeouts on maps with a channel, false channels (a channel declared that is not valid in the truth),
and runs on maps without any true channel (where a timeout is the right answer).
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict


def table(path: str, a: str = "pbacs", b: str = "pursuit") -> list[str]:
    rows = list(csv.DictReader(open(path, newline="")))
    by = defaultdict(list)
    for r in rows:
        by[(r["policy"], int(r["vehicles"]))].append(r)
    out = [f"`{path}`", "",
           f"| vehicles | runs | {a} mean (s) | {b} mean (s) | change | {a} time / bound | {b} time / bound | "
           f"timeouts {a} / {b} | false channels {a} / {b} | no-channel maps |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for n in sorted({k[1] for k in by}):
        ra, rb = by.get((a, n), []), by.get((b, n), [])
        both = {(r["scenario"], r["run"]) for r in ra} & {(r["scenario"], r["run"]) for r in rb}
        ra = [r for r in ra if (r["scenario"], r["run"]) in both]  # paired: runs both methods finished
        rb = [r for r in rb if (r["scenario"], r["run"]) in both]
        if not ra or not rb:
            continue

        def stats(rs):
            ok = [r for r in rs if math.isfinite(float(r["lower_bound_s"]))]
            t = [float(r["mission_time_s"]) for r in ok]
            ratio = [float(r["mission_time_s"]) / float(r["lower_bound_s"]) for r in ok]
            to = sum(r["timed_out"] == "True" for r in ok)
            false = sum(r["found"] == "True" and r["valid"] != "True" for r in rs)
            return sum(t) / len(t), sum(ratio) / len(ratio), to, false, len(rs) - len(ok)

        ma, qa, toa, fa, na = stats(ra)
        mb, qb, tob, fb, _ = stats(rb)
        out.append(f"| {n} | {len(rb)} | {ma:.0f} | {mb:.0f} | {100 * (mb - ma) / ma:+.0f} % | {qa:.2f} | {qb:.2f} | "
                   f"{toa} / {tob} | {fa} / {fb} | {na} |")
    return out


def main(argv=None) -> int:
    paths = sys.argv[1:] if argv is None else argv
    if not paths:
        raise SystemExit("give one or more results.csv files")
    for p in paths:
        print("\n".join(table(p)))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
