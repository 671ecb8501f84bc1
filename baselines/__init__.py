"""baselines: the Monte Carlo benchmark that reproduces the PBACS paper's comparison.

``python -m baselines.benchmark`` (console script ``channel-bench``) runs lawnmower, UCB, MVI and
PBACS with 1-4 vehicles on the paper's scenarios, locally with a process pool or on a Dask cluster,
and writes ``results.csv``, ``channels.jsonl``, ``config.json``, ``report.md`` and figures.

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

Version history
* v0: first release.
"""

from baselines.protocol import PROTOCOLS, RunSpec, build_runs, run_seed

__all__ = ["PROTOCOLS", "RunSpec", "build_runs", "run_seed"]
