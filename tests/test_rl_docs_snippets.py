"""The code snippets of ``docs/rl.md`` run, each where its library is importable.

A snippet is the ```python block after a ``<!-- snippet: NAME -->`` line. RLlib and BenchMARL are
not in the ``rl`` extra: RLlib (``ray[rllib]``) is a heavy install, and BenchMARL 1.5.2 requires
torchrl < 0.12 and torchvision, which conflict with the extra's torchrl 0.15 for torch 2.13; their
snippets are skipped where the library is missing, with that reason.
"""

from __future__ import annotations

import pathlib
import re

import pytest

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "rl.md"
_BLOCK = re.compile(r"<!-- snippet: (\S+) -->\s*```python\n(.*?)```", re.S)


def snippets() -> dict[str, str]:
    return dict(_BLOCK.findall(DOC.read_text()))


def test_the_doc_has_its_snippets():
    # Breaks if a snippet is renamed or its marker lost (the tests below would then test nothing).
    assert {"sb3", "torchrl", "rllib", "benchmarl"} <= set(snippets())


def _run(name):
    exec(compile(snippets()[name], f"docs/rl.md:{name}", "exec"), {"__name__": f"snippet_{name}"})


def test_sb3_snippet():
    pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    _run("sb3")


@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning")
def test_torchrl_snippet():
    pytest.importorskip("torchrl", reason="torchrl is not installed (the rl extra)")
    _run("torchrl")


def test_rllib_snippet():
    pytest.importorskip("ray.rllib", reason="RLlib (ray[rllib]) is not installed: not in the rl extra (a heavy "
                                            "install); pip install 'ray[rllib]' to run this snippet")
    _run("rllib")


def test_benchmarl_snippet():
    pytest.importorskip("benchmarl", reason="BenchMARL is not installed: 1.5.2 requires torchrl<0.12 and "
                                            "torchvision, which conflict with the rl extra's torchrl 0.15 (torch 2.13)")
    _run("benchmarl")
