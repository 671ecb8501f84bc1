"""The code snippets of ``docs/rl.md`` run, each where its library is importable.

A snippet is the ```python block after a ``<!-- snippet: NAME -->`` line. RLlib (the ``rllib`` extra) runs
in CI: with ``CI=true`` a missing RLlib fails instead of skipping. No BenchMARL release imports beside the
``rl`` extra's TorchRL 0.15 (docs/rl.md states the conflict): its TorchRL-only part (``benchmarl-env``)
is tested here, the Task over it skips where BenchMARL is missing.
"""

from __future__ import annotations

import pathlib
import re

import pytest

from tests.conftest import need_rllib

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "rl.md"
_BLOCK = re.compile(r"<!-- snippet: (\S+) -->\s*```python\n(.*?)```", re.S)


def snippets() -> dict[str, str]:
    return dict(_BLOCK.findall(DOC.read_text()))


def test_the_doc_has_its_snippets():
    # Breaks if a snippet is renamed or its marker lost (the tests below would then test nothing).
    assert {"sb3", "torchrl", "rllib", "benchmarl-env", "benchmarl"} <= set(snippets())


def _run(name, namespace=None):
    """Run snippet ``name`` (in ``namespace``, to continue an earlier snippet); return its namespace."""
    namespace = {"__name__": f"snippet_{name}"} if namespace is None else namespace
    exec(compile(snippets()[name], f"docs/rl.md:{name}", "exec"), namespace)
    return namespace


def test_sb3_snippet():
    pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    _run("sb3")


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning")
def test_torchrl_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
    _run("torchrl")


def test_rllib_snippet(monkeypatch):
    # PPO, two iterations, two env runners on a local Ray instance (the slowest test here: Ray's start).
    need_rllib()
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    result = _run("rllib")["result"]
    assert result["training_iteration"] == 2
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 2 * 256


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning")
def test_benchmarl_env_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
    ns = _run("benchmarl-env")
    env, spec_of = ns["env"], ns["spec_of"]
    assert set(env.group_map) == {"usv"}
    for key in ("observation", "action_mask", "info"):
        assert list(spec_of(env, key)["usv"].keys()) == [key]
    assert set(env.observation_spec["usv"].keys()) >= {"observation", "action_mask", "info"}  # not pruned
    td = env.rollout(5, break_when_any_done=False)
    assert td["usv", "observation"].shape[:2] == (5, 2)


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning")
def test_benchmarl_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
    pytest.importorskip("benchmarl", reason="BenchMARL is not importable beside the rl extra's torchrl 0.15 "
                                            "(docs/rl.md: 1.5.2 requires torchrl<0.12; 1.5.1 imports "
                                            "torchrl.collectors.SyncDataCollector, gone in 0.15)")
    _run("benchmarl", _run("benchmarl-env"))
