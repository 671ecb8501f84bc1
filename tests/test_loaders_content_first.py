"""A file that is not what its extension says is reported as such before any missing argument."""

from __future__ import annotations

import pytest

import channel_env
from channel_env.bathymetry import BathymetryError


@pytest.mark.parametrize("content", [b"\x00\x01\x02garbage\xff\xfe\n", bytes(range(256)) * 4], ids=["garbage", "all-bytes"])
def test_a_binary_csv_is_not_text_before_it_lacks_a_cell_size(tmp_path, content):
    f = tmp_path / "survey.csv"
    f.write_bytes(content)
    for kw in ({}, {"cell_size_m": 20.0}):
        with pytest.raises(BathymetryError, match="is not a text file of soundings") as e:
            channel_env.load_bathymetry(f, **kw)
        assert "cell_size_m" not in str(e.value)


def test_a_text_csv_of_words_names_its_line_before_the_cell_size(tmp_path):
    f = tmp_path / "notes.csv"
    f.write_text("x,y,depth\n1,2,three\n")
    with pytest.raises(BathymetryError) as e:
        channel_env.load_bathymetry(f)
    assert "line 2" in str(e.value) and "cell_size_m" not in str(e.value)


def test_good_soundings_still_ask_for_the_cell_size(tmp_path):
    f = tmp_path / "ok.csv"
    f.write_text("x,y,depth\n" + "".join(f"{x},{y},{20 + x % 3}\n" for x in range(0, 100, 10) for y in range(0, 100, 10)))
    with pytest.raises(BathymetryError, match="cell_size_m is required for soundings"):
        channel_env.load_bathymetry(f)
