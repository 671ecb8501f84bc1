"""What importing each layer loads, checked at run time in a fresh interpreter (``sys.modules``).

The onboard layer runs on a vehicle computer behind the hardware bridge: importing it must not load
PettingZoo, Gymnasium, the simulator or matplotlib. The map and loader packages must not load
PettingZoo either. A source-text check would miss a package ``__init__`` that imports the env eagerly
(which is what happened before): these tests import for real.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
FORBIDDEN = ("pettingzoo", "gymnasium", "matplotlib", "channel_env.sim", "channel_env.channel_search",
             "channel_env.rendering")


def loaded_after(statement: str) -> list[str]:
    """Module names in ``sys.modules`` after running ``statement`` in a fresh interpreter."""
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def offenders(mods: list[str], prefixes=FORBIDDEN) -> list[str]:
    return [m for m in mods if any(m == p or m.startswith(p + ".") for p in prefixes)]


@pytest.mark.parametrize("statement", [
    "import channel_env",
    "import channel_env.onboard",
    "from channel_env.onboard import OnboardAutonomy, MapGeometry, Radio, encode",
    # building an autonomy stack with each estimator and fusion loads their modules too
    "import channel_env.onboard.estimators as e, channel_env.onboard.fusion as f\n"
    "[e.estimator_class(n) for n in e.estimator_names()]; [f.fusion_class(n) for n in f.fusion_names()]",
])
def test_onboard_layer_loads_no_simulator_pettingzoo_gymnasium_or_matplotlib(statement):
    # Breaks when any module on this import path (the package __init__ included) imports the env,
    # the simulator, gymnasium/pettingzoo or matplotlib at import time.
    assert offenders(loaded_after(statement)) == []


@pytest.mark.parametrize("statement", [
    "import channel_env.maps",
    "import channel_env.loaders",
    "import channel_env.maps as m\nm.make_scenario('test-straight')",
    "import channel_env\nchannel_env.load_bathymetry([[30.0, 30.0], [30.0, 30.0]], cell_size_m=5.0)",
])
def test_maps_and_loaders_load_no_pettingzoo(statement):
    assert offenders(loaded_after(statement)) == []


def test_the_env_still_loads_on_first_use():
    # The lazy table must still reach the env (a broken lazy name would pass the tests above).
    mods = loaded_after("import channel_env\nchannel_env.channel_search_v0.parallel_env")
    assert "pettingzoo" in mods and "channel_env.channel_search" in mods
