"""The report's per-map figures: built-in named maps by default, seeded random maps only on request
(``--map-figures all``, also with ``--report-only``), and no file name Windows cannot check out."""

from __future__ import annotations

import pytest

from baselines import benchmark
from baselines.report import file_stem, write_report
from baselines.sweep import label

ARGV = ["--scenarios", "test-straight", "random:3", "--policies", "lawnmower", "--vehicles", "1", "--runs", "1",
        "--env", "estimator=cell_kalman", "--env", "max_time_s=1500", "--workers", "1", "--no-progress",
        "--no-profile"]
BAD = set('<>:"/\\|?*')


def _figs(d):
    return sorted(p.name for p in d.iterdir() if p.name.startswith("channels_") and p.suffix in (".png", ".svg"))


def test_random_map_figures_only_on_request_and_no_colon_in_any_name(tmp_path):
    out = tmp_path / "b"
    assert benchmark.main([*ARGV, "--out", str(out)]) == 0
    assert _figs(out) == ["channels_test-straight.png", "channels_test-straight.svg"]
    md = (out / "report.md").read_text()
    assert "channels_test-straight.png" in md and "channels_random" not in md
    assert benchmark.main(["--report-only", "--out", str(out), "--map-figures", "all"]) == 0
    assert _figs(out) == ["channels_random-3.png", "channels_random-3.svg", "channels_test-straight.png",
                          "channels_test-straight.svg"]
    assert "](channels_random-3.png)" in (out / "report.md").read_text()
    assert not [p for p in out.rglob("*") if BAD & set(p.name)]
    for f in (out / "channels_random-3.png", out / "channels_test-straight.png"):
        f.unlink()
    write_report(out, map_figures="none")
    assert not [p for p in out.iterdir() if p.name.startswith("channels_") and p.suffix == ".png"]
    assert "channels_" not in (out / "report.md").read_text().replace("channels.geojson", "")
    with pytest.raises(ValueError, match="map_figures"):
        write_report(out, map_figures="some")


def test_file_stems_and_sweep_labels_hold_no_character_windows_refuses():
    assert file_stem("random:1000") == "random-1000"
    for name in ("random:1000", 'a<b>c"d|e?f*g', "dir/sub\\x"):
        assert not BAD & set(file_stem(name)) and not BAD & set(label(name))
