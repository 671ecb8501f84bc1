"""``channel_env/ChannelSearch-v0`` stays registered whatever is imported between ``import channel_env``
and ``gymnasium.make``: a probe that only looks Gymnasium up (``importlib.util.find_spec``), and the
RL libraries that probe or import it (TorchRL, Stable-Baselines3, SuperSuit)."""

from __future__ import annotations

import importlib.util
import pathlib
import subprocess
import sys

import pytest

from channel_env.single_vehicle import ENV_ID

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROBE = "import importlib.util\nassert importlib.util.find_spec('gymnasium') is not None"
LIBS = {"torchrl": "from torchrl.envs import PettingZooWrapper", "stable_baselines3": "import stable_baselines3",
        "supersuit": "import supersuit"}


def _make_both_ids(prelude: str) -> str:
    code = (f"{prelude}\nimport gymnasium\n"
            f"for env_id in ({ENV_ID!r}, 'channel_env:' + {ENV_ID!r}):\n"
            "    env = gymnasium.make(env_id, scenario='test-straight', estimator='cell_kalman')\n"
            "    obs, info = env.reset(seed=0)\n"
            "    print(env_id, obs['observation'].shape)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_a_find_spec_probe_before_the_import_keeps_the_id():
    # The one-shot finder was consumed by this probe: NamespaceNotFound on make.
    out = _make_both_ids(f"import channel_env\n{PROBE}\n{PROBE}")
    assert out.count("(") == 2


def test_rl_libraries_imported_after_channel_env_keep_the_id():
    # One interpreter imports all three (each costs seconds): a probe in any of them would break make.
    # (Imported before channel_env, they leave gymnasium imported or not; both cases are
    # test_gym_single_vehicle's import-order test.)
    libs = [lib for lib in sorted(LIBS) if importlib.util.find_spec(lib) is not None]
    if not libs:
        pytest.skip("torchrl, stable_baselines3, supersuit not installed (the rl extra: pip install -e '.[rl]')")
    imports = "\n".join(LIBS[lib] for lib in libs)
    assert _make_both_ids(f"import channel_env\n{imports}").count("(") == 2


def test_import_channel_env_still_loads_no_gymnasium():
    code = f"import sys, channel_env\n{PROBE}\nprint('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
