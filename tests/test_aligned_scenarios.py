"""The aligned variants ``paper-K-aligned`` (channel_env.maps.paper): a lawnmower lane runs down a channel."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env import make_scenario, scenarios
from channel_env.maps import aligned_scenarios


def _deep_columns(b):
    deep = b.deep_mask(b.threshold_ft)
    return [c for c in range(b.shape[1]) if deep[:, c].any() and (deep[:, c] | ~b.navigable[:, c]).all()]


@pytest.mark.parametrize("name", aligned_scenarios())
def test_aligned_variant_has_a_lane_down_its_channel(name):
    b = make_scenario(name)
    base = make_scenario(name.removesuffix("-aligned"))
    assert _deep_columns(base) == []  # the paper fields design the lucky lane out
    cols = _deep_columns(b)
    assert len(cols) >= 3  # a channel 3 cells wide along grid columns, deep from edge to edge
    assert b.true_channel() is not None and b.name == name and b.description.startswith("Aligned variant")
    assert b.shape == base.shape and np.array_equal(b.navigable, base.navigable)


def test_names_and_errors():
    assert aligned_scenarios() == ["paper-1-aligned", "paper-3-aligned", "paper-4-aligned", "paper-7-aligned",
                                   "paper-9-aligned"]
    assert not set(aligned_scenarios()) & set(scenarios())  # not in the paper protocol's list
    with pytest.raises(ValueError, match="unknown scenario"):
        make_scenario("paper-2-aligned")  # its channel is diagonal: no aligned variant
    # the mirror pair stays a mirror pair
    a, m = make_scenario("paper-1-aligned"), make_scenario("paper-7-aligned")
    assert np.allclose(np.nan_to_num(a.depth_ft[:, ::-1]), np.nan_to_num(m.depth_ft))
