"""Typed settings (:mod:`channel_env.onboard.settings`) and the plug-in registry
(:mod:`channel_env.onboard.registry`), each rule by hand: fast tests for the mutation run."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env.onboard.estimators.base import Estimator
from channel_env.onboard.estimators.cell_kalman import CellKalman
from channel_env.onboard.registry import Registry
from channel_env.onboard.settings import (
    Setting,
    by_name,
    defaults,
    format_default,
    markdown_table,
    unknown_keys,
)


def _bad(st, v, msg):
    with pytest.raises(ValueError, match=msg):
        st.check(v)


def test_float_bounds_closed_and_open():
    st = Setting("x", 1.0, "doc", lo=0.0, hi=16.0)
    assert st.check(0) == 0.0 and isinstance(st.check(3), float) and st.check(16.0) == 16.0
    _bad(st, -1e-9, r"^must be >= 0 and <= 16, got -1e-09$")
    _bad(st, 16.0001, r"^must be >= 0 and <= 16, got 16.0001$")
    op = Setting("x", 1.0, "doc", lo=0.0, hi=16.0, lo_open=True, hi_open=True)
    _bad(op, 0.0, r"^must be > 0 and < 16, got 0.0$")
    _bad(op, 16, r"^must be > 0 and < 16, got 16$")
    assert op.check(1e-9) == 1e-9 and op.check(15.999) == 15.999
    for v in (True, "1", float("nan"), float("inf"), None, [1]):
        _bad(st, v, r"^must be a finite number >= 0 and <= 16, got ")
    assert Setting("y", 1.0, "doc").check(np.float32(2.5)) == 2.5
    assert Setting("y", 1.0, "doc", hi=3.0).describe() == "a finite number <= 3"
    assert Setting("y", 1.0, "doc", lo=2.0).bounds_text() == ">= 2"
    assert Setting("y", 1.0, "doc").bounds_text() == "" and Setting("y", 1.0, "doc").describe() == "a finite number"


def test_int_odd_none_and_words():
    st = Setting("w", 11, "doc", kind="int", lo=3, odd=True)
    assert st.check(5.0) == 5 and type(st.check(5.0)) is int
    assert st.describe() == "an odd integer >= 3"
    _bad(st, 4, r"^must be odd, got 4$")
    _bad(st, 5.5, r"^must be an odd integer >= 3, got 5.5$")
    _bad(st, 1, r"^must be >= 3, got 1$")
    _bad(st, None, "must be an odd integer >= 3, got None")
    n = Setting("n", None, "doc", kind="int", lo=1, none_ok=True)
    assert n.check(None) is None and n.describe() == "an integer >= 1 or None"
    assert Setting("q", 1, "doc", kind="int").describe() == "an integer"
    assert Setting("q", 1, "doc", what="a list of cells").describe() == "a list of cells"


def test_bool_str_choice_dict_any():
    b = Setting("b", True, "doc", kind="bool")
    assert b.check(np.bool_(False)) is False and b.check(True) is True
    _bad(b, 1, r"^must be true or false, got 1$")
    _bad(b, "yes", "must be true or false")
    s = Setting("s", "a", "doc", kind="str")
    assert s.check("x") == "x"
    _bad(s, " ", r"^must be a non-empty string, got ' '$")
    _bad(s, 3, "must be a non-empty string, got 3")
    c = Setting("c", "a", "doc", kind="choice", choices=("a", "b"))
    assert c.check("b") == "b" and c.describe() == "'a' or 'b'"
    _bad(c, "z", r"^must be one of 'a', 'b', got 'z'$")
    _bad(c, 1, "must be one of 'a', 'b', got 1")
    cn = Setting("c", None, "doc", kind="choice", choices=("a",), none_ok=True)
    _bad(cn, "z", r"^must be one of 'a' or None, got 'z'$")
    d = Setting("d", {}, "doc", kind="dict")
    opts = {"k": 1}
    assert d.check(opts) is opts
    _bad(d, [1], r"^must be a table \(dict\) of options, got list$")
    a = Setting("a", (), "doc", kind="any")
    obj = object()
    assert a.check(obj) is obj and a.describe() == "see its description"
    with pytest.raises(ValueError, match=r"setting 'k': kind must be one of .*got 'number'"):
        Setting("k", 1, "doc", kind="number")


def test_defaults_tables_and_unknown_keys():
    d = {"k": [1]}
    sts = (Setting("a", 1.5, "first"), Setting("b", d, "second", kind="dict"), Setting("c", "x", "third", kind="str"),
           Setting("e", True, "fourth", kind="bool"), Setting("f", 7, "fifth", kind="int"), Setting("g", 1e20, "big"),
           Setting("h", 0.25, "quarter"))
    got = defaults(sts)
    assert got["b"] == d and got["b"] is not d and got["b"]["k"] is not d["k"]
    assert by_name(sts)["c"] is sts[2] and list(by_name(sts)) == list("abcefgh")
    assert [format_default(s) for s in sts] == ["1.5", "``{'k': [1]}``", '``"x"``', "True", "7", "1e+20", "0.25"]
    assert format_default(Setting("t", (1, 2), "doc", kind="any")) == "``(1, 2)``"
    assert format_default(Setting("t", 2.0, "doc")) == "2.0"
    table = markdown_table(sts[:1]).splitlines()
    assert table == ["| key | default | values | meaning |", "|---|---|---|---|",
                     "| ``a`` | 1.5 | a finite number | first |"]
    assert unknown_keys({"a": 1, "bb": 2, "zzzz": 3, "cc": 4}, sts) == \
        ["'bb' (did you mean 'b'?)", "'cc' (did you mean 'c'?)", "'zzzz'"]
    assert unknown_keys({"a": 1}, sts) == []


def test_the_registry_loads_by_name_and_checks_what_it_is_given():
    reg = Registry("estimator", Estimator, {"ck": "channel_env.onboard.estimators.cell_kalman:CellKalman"})
    assert reg.names() == ["ck"] and reg.get("ck") is CellKalman and reg.classes == {}

    class Mine(CellKalman):
        pass

    reg.register("mine", Mine)
    assert reg.names() == ["ck", "mine"] and reg.get("mine") is Mine
    assert reg.specs["mine"] == f"{Mine.__module__}:{Mine.__qualname__}"
    reg.register("mine", "channel_env.onboard.estimators.cell_kalman:CellKalman")  # a spec replaces the class
    assert reg.get("mine") is CellKalman and "mine" not in reg.classes
    with pytest.raises(ValueError, match=r"unknown estimator 'nope'; choose one of \['ck', 'mine'\]"):
        reg.get("nope")
    for bad in ("", "  ", 3):
        with pytest.raises(ValueError, match="a estimator name must be a non-empty str, got"):
            reg.register(bad, Mine)
    for spec in ("module.only", ":Cls", "mod:"):
        with pytest.raises(ValueError, match=f"estimator target '{spec}' must be 'module:Class' or a Estimator subclass"):
            reg.register("x", spec)
    with pytest.raises(TypeError, match="estimator target must be a Estimator subclass or 'module:Class', got <class 'int'>"):
        reg.register("x", int)
    with pytest.raises(TypeError, match="got 3"):
        reg.register("x", 3)
    assert reg.names() == ["ck", "mine"]


# --------------------------------------------------------------------------- the survivors' tests (docs/mutation.md)
def test_onboard_config_errors_name_the_key_and_the_value():
    from channel_env.onboard import OnboardConfig, OnboardConfigError
    from channel_env.onboard.config import RESERVED_ESTIMATOR_OPTIONS

    with pytest.raises(OnboardConfigError, match=r"^min_confidence must be .*got -1") as e:
        OnboardConfig(min_confidence=-1)
    assert e.value.key == "min_confidence" and e.value.why.startswith("must be ")
    with pytest.raises(OnboardConfigError, match=r"^estimator 'nope' is unknown; choose one of \[.*'exact_gp'") as e:
        OnboardConfig(estimator="nope")
    assert e.value.key == "estimator"
    with pytest.raises(OnboardConfigError, match=r"^fusion 'nope' is unknown; choose one of \[.*'mdkc'") as e:
        OnboardConfig(fusion="nope")
    assert e.value.key == "fusion"
    with pytest.raises(OnboardConfigError, match=r"^estimator_options has unknown option\(s\) 'kss' \(did you mean "
                                                 r"'ks'\?\) for ExactGP; it takes \[.*'ks'.*\]") as e:
        OnboardConfig(estimator_options={"ks": 0.01, "kss": 1})
    assert e.value.key == "estimator_options"
    reserved = sorted(RESERVED_ESTIMATOR_OPTIONS)[0]
    with pytest.raises(OnboardConfigError, match=f"'{reserved}' \\(set by the env\\)"):
        OnboardConfig(estimator_options={reserved: 1})
    # the options of the whole __init__ chain are known: the class's own and those it forwards to its base
    cfg = OnboardConfig(estimator_options={"ks": 0.01, "form": "dense"}, fusion_options={"q": 0.001, "local": False})
    assert dict(cfg.estimator_options) == {"ks": 0.01, "form": "dense"}
    with pytest.raises(OnboardConfigError, match="fusion_options has unknown option"):
        OnboardConfig(fusion_options={"owner": "x"})          # a positional argument of the fusion, not an option


def test_unknown_keys_of_any_type_and_a_bad_codec_name():
    from channel_env.onboard import codec

    sts = (Setting("a", 1.0, "doc"),)
    assert unknown_keys({1: 0, "zz": 0, "a": 1}, sts) == ["1", "'zz'"]
    with pytest.raises(codec.CodecError, match=r"^source 'bad name' is not a name of 1-64 characters"):
        codec.encode("bad name", "topic", b"x", 1)


def test_the_default_add_cells_places_soundings_at_the_cell_centres():
    import channel_env
    from channel_env.onboard import MapGeometry
    from channel_env.onboard.estimators import make_estimator

    g = MapGeometry.from_bathymetry(channel_env.Bathymetry(np.full((3, 4), 20.0), 20.0, name="mut"))
    est = make_estimator("fast_gpr", g)                         # bins_cells = False: the base's add_cells
    est.add_cells(np.array([0, -1, 5]), np.array([20.0, 99.0, 21.0]))
    assert est.n_samples == 2
    np.testing.assert_array_equal(est._xy[:2], g.centers_xy[[0, 5]])
    np.testing.assert_array_equal(est._d[:2], [20.0, 21.0])
    np.testing.assert_array_equal(est._t[:2], [0.0, 0.0])
    est.add_cells([], [])
    est.add_cells([-1], [3.0])
    assert est.n_samples == 2


def test_the_plug_in_bases_name_the_class_and_the_bad_value():
    import channel_env
    from channel_env.onboard import MapGeometry
    from channel_env.onboard.estimators import make_estimator
    from channel_env.onboard.fusion.share_soundings import ShareSoundings

    g = MapGeometry.from_bathymetry(channel_env.Bathymetry(np.full((3, 4), 20.0), 20.0, name="mut"))
    with pytest.raises(TypeError, match=r"^ExactGP got unknown option\(s\): \['bogus'\]$"):
        make_estimator("exact_gp", g, bogus=1)
    with pytest.raises(ValueError, match=r"^noise_var_ft2 must be > 0, got 0$"):
        make_estimator("cell_kalman", g, noise_var_ft2=0)
    est = make_estimator("cell_kalman", g)
    assert isinstance(est.rng, np.random.Generator)
    with pytest.raises(TypeError, match=r"^ShareSoundings got unknown option\(s\): \['bogus'\]$"):
        ShareSoundings("a", g, None, est, bogus=1)
    f = ShareSoundings("a", g, None, est)
    assert isinstance(f.rng, np.random.Generator) and f.n_vehicles == 1
    assert f.stats == {"epochs": 0, "messages_used": 0, "soundings_received": 0, "duplicates": 0}
    np.testing.assert_array_equal(f.sounded, np.zeros(12, bool))
    f.mark_sounded([3, 3, 11])
    assert np.flatnonzero(f.sounded).tolist() == [3, 11]


def test_a_fusion_without_rounds_says_so():
    import channel_env
    from channel_env.onboard import MapGeometry
    from channel_env.onboard.estimators import make_estimator
    from channel_env.onboard.fusion.base import Fusion

    class Quiet(Fusion):
        def next_event_time(self):
            return float("inf")

        def send_phase(self, t):
            pass

        def receive_phase(self, t):
            return False

    g = MapGeometry.from_bathymetry(channel_env.Bathymetry(np.full((3, 4), 20.0), 20.0, name="mut"))
    f = Quiet("a", g, None, make_estimator("cell_kalman", g))
    with pytest.raises(NotImplementedError, match="^Quiet cannot skip rounds$"):
        f.skip_to(10.0)
    with pytest.raises(NotImplementedError, match="^Quiet does not say its round period$"):
        f.period_s  # noqa: B018  (the property access is what raises)
    assert f.on_own_soundings(np.zeros(1), np.zeros((1, 2)), np.zeros(1)) is None
