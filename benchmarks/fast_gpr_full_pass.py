"""Fast GPR's combinations on one vehicle's full lawnmower pass: deep cells found, shallow cells over-shot.

The track, soundings and schedule of ``tests/test_fast_gpr.py`` (a boustrophedon of the whole map, sonar
seed 0, an estimate every 40 s, subsets from seed 1). Per map and combination it prints the share of
interior cells deeper than threshold + 1 ft that the final map holds at or above the threshold, the
cells truly shallower than the threshold held at or above it, the largest over-estimate of a shallow
cell, whether the channel test's path on the final map is a valid channel, and the cells thawed.

Usage: ``python benchmarks/fast_gpr_full_pass.py [--scenarios paper-1 paper-6 test-straight]``
(about a minute per map).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

COMBINATIONS = {"authors' (mean)": {"combine": "mean", "thaw_sd": None},
                "informed, no thawing": {"thaw_sd": None},
                "informed, thaw_sd=3 (default)": {}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["paper-1", "paper-6", "test-straight"])
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_fast_gpr import _channel_check, _run

    import channel_env
    from channel_env.onboard.geometry import MapGeometry

    print("| map | combination | deep interior cells estimated deep | shallow cells estimated deep | "
          "largest over-estimate of a shallow cell (ft) | valid channel | thawed |")
    print("|---|---|---|---|---|---|---|")
    for scen in args.scenarios:
        b = channel_env.make_scenario(scen)
        g = MapGeometry.from_bathymetry(b)
        shallow = g.navigable & (b.depth_ft < g.threshold_ft)
        for name, opts in COMBINATIONS.items():
            est, (mean, _) = _run(b, g, **opts)
            share, path = _channel_check(b, g, mean)
            m2 = mean.reshape(g.shape)
            over = int((shallow & (m2 >= g.threshold_ft)).sum())
            err = float((m2[shallow] - b.depth_ft[shallow]).max())
            valid = path is not None and b.is_valid_channel(path)
            print(f"| {scen} | {name} | {share:.1%} | {over} | {err:.2f} | {valid} | {est.thawed} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
