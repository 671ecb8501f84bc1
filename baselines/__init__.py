"""baselines: the Monte Carlo benchmark of the PBACS paper's comparison, run on our maps.

``python -m baselines.benchmark`` (console script ``channel-bench``) runs lawnmower, UCB, MVI and
PBACS with 1-4 vehicles on our ``paper-*`` scenarios (designed in the spirit of the paper's, whose
grids are not public), locally with a process pool or on a Dask cluster, and writes ``results.csv``,
``channels.jsonl``, ``config.json``, ``report.md`` (the paper's Table I beside ours: the counts
differ) and figures. With no arguments it runs the ``quick`` protocol.

Modules
-------
:mod:`baselines.protocol`
    The run lists (``paper``: 640 runs, ``quick``) and each run's seed.
:mod:`baselines.execute`
    Running the runs (process pool or Dask), resumable append-only results.
:mod:`baselines.report`
    ``report.md``, Table I, Figures 3 and 4, the found channels, GeoJSON, the speed profile.
:mod:`baselines.benchmark`
    The command line.
"""

from baselines.protocol import PROTOCOLS, RunSpec, build_runs, run_seed

__all__ = ["PROTOCOLS", "RunSpec", "build_runs", "run_seed"]
