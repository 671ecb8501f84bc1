"""The onboard autonomy's configuration: :class:`OnboardConfig`, typed, frozen, checked once.

What a vehicle's :class:`~channel_env.onboard.autonomy.OnboardAutonomy` needs to know, the same in the
env (built from the env config: :meth:`OnboardConfig.from_env_config`) and on a vehicle (the bridge's
mission file ``[onboard]`` table): built by :meth:`OnboardAutonomy.from_config
<channel_env.onboard.autonomy.OnboardAutonomy.from_config>`. Its keys, defaults and bounds are
:data:`ONBOARD_SETTINGS` (:class:`~channel_env.onboard.settings.Setting`), the one source the env
config and the mission file take theirs from.

| key | default | meaning |
|---|---|---|
| ``estimator`` | ``"exact_gp"`` | a name of :func:`channel_env.onboard.estimators.estimator_names` |
| ``estimator_options`` | ``{}`` | keyword options of the estimator (names checked against its ``__init__``) |
| ``fusion`` | None | map fusion; None = the estimator's ``default_fusion`` |
| ``fusion_options`` | ``{}`` | keyword options of the fusion (names checked) |
| ``map_period_s`` | 40.0 | seconds between map epochs where the estimator takes it from the config (:meth:`Estimator.map_period_options <channel_env.onboard.estimators.base.Estimator.map_period_options>`: ``cell_kalman`` with ``share_soundings``) |
| ``noise_std_ft`` | 1.0 | the sonar's reading noise (the estimators' noise variance is its square, at least 1e-6) |
| ``min_confidence`` | 99.0 | readings are kept when confidence > this (%) |
| ``outlier_gate_k`` | 5.0 | the outlier gate's k (None = off; :mod:`channel_env.onboard.outlier_gate`) |
| ``channel_test`` | ``"mean"`` | ``"mean"`` or ``"confident"`` (:mod:`channel_env.onboard.autonomy`) |
| ``channel_confidence`` | 0.95 | ``p`` of the ``"confident"`` test, in (0.5, 1) |
| ``channel_sounded`` | True | every channel cell must hold a sounding |

A bad value raises :class:`OnboardConfigError` (a ``ValueError``) whose ``key`` and ``why`` let each
front end name the key its own way (``config 'outlier_gate_k' must be ...``, ``onboard.outlier_gate_k:
must be ...``).
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping

from channel_env.onboard.settings import Setting, by_name

CHANNEL_TESTS = ("mean", "confident")

ONBOARD_SETTINGS: tuple[Setting, ...] = (
    Setting("estimator", "exact_gp", "a name from ``channel_env.onboard.estimators.estimator_names()``", "str",
            what="an estimator name (``estimator_names()``)"),
    Setting("estimator_options", {}, "keyword options of the estimator", "dict"),
    Setting("fusion", None, "map fusion; None = the estimator's default", "str", none_ok=True,
            what="a fusion name (``fusion_names()``) or None"),
    Setting("fusion_options", {}, "keyword options of the fusion", "dict"),
    Setting("map_period_s", 40.0, "seconds between map epochs, where the estimator takes it from the config "
            "(``cell_kalman`` with ``share_soundings``)", lo=0, lo_open=True),
    Setting("noise_std_ft", 1.0, "the sonar's reading noise, ft", lo=0),
    Setting("min_confidence", 99.0, "readings are kept when confidence > this (%)", lo=0, hi=100),
    Setting("outlier_gate_k", 5.0, "onboard outlier gate: k robust sd (None = off)", lo=0, lo_open=True,
            none_ok=True),
    Setting("channel_test", "mean", "the channel test's cell rule", "choice", choices=CHANNEL_TESTS),
    Setting("channel_confidence", 0.95, "``p`` of the ``\"confident\"`` test", lo=0.5, hi=1.0, lo_open=True,
            hi_open=True),
    Setting("channel_sounded", True, "every channel cell must hold a sounding (False: belief only)", "bool"),
)
SETTINGS = by_name(ONBOARD_SETTINGS)
#: Option names the builder sets itself (refused in ``estimator_options`` / ``fusion_options``).
RESERVED_ESTIMATOR_OPTIONS = ("geometry", "noise_var_ft2", "rng")
RESERVED_FUSION_OPTIONS = ("owner", "geometry", "radio", "estimator", "n_vehicles", "rng")


class OnboardConfigError(ValueError):
    """A bad onboard setting: ``key`` (its name) and ``why`` (``"must be ..., got ..."``)."""

    def __init__(self, key: str, why: str):
        super().__init__(f"{key} {why}")
        self.key, self.why = key, why


@dataclasses.dataclass(frozen=True)
class OnboardConfig:
    """A checked onboard configuration (module docstring); option tables are read-only mappings."""

    estimator: str = "exact_gp"
    estimator_options: Mapping = dataclasses.field(default_factory=dict)
    fusion: str | None = None
    fusion_options: Mapping = dataclasses.field(default_factory=dict)
    map_period_s: float = 40.0
    noise_std_ft: float = 1.0
    min_confidence: float = 99.0
    outlier_gate_k: float | None = 5.0
    channel_test: str = "mean"
    channel_confidence: float = 0.95
    channel_sounded: bool = True

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Mapping) and not isinstance(v, dict):
                v = dict(v)
            try:
                v = SETTINGS[f.name].check(v)
            except ValueError as e:
                raise OnboardConfigError(f.name, str(e)) from None
            if isinstance(v, dict):
                v = types.MappingProxyType(_plain(v))
            object.__setattr__(self, f.name, v)
        self._check_names()

    def _check_names(self) -> None:
        from channel_env.onboard.estimators import estimator_class, estimator_names
        from channel_env.onboard.fusion import fusion_class, fusion_names

        if self.estimator not in estimator_names():
            raise OnboardConfigError("estimator", f"{self.estimator!r} is unknown; choose one of {estimator_names()}")
        if self.fusion is not None and self.fusion not in fusion_names():
            raise OnboardConfigError("fusion", f"{self.fusion!r} is unknown; choose one of {fusion_names()}")
        est = estimator_class(self.estimator)
        check_option_names("estimator_options", est, self.estimator_options, RESERVED_ESTIMATOR_OPTIONS)
        check_option_names("fusion_options", fusion_class(self.fusion or est.default_fusion), self.fusion_options,
                           RESERVED_FUSION_OPTIONS)

    @classmethod
    def from_env_config(cls, cfg) -> OnboardConfig:
        """The onboard part of an env config (its ``sonar_noise_std_ft`` is the onboard ``noise_std_ft``)."""
        return cls(**{k: cfg["sonar_noise_std_ft"] if k == "noise_std_ft" else cfg[k] for k in SETTINGS})

    @classmethod
    def from_table(cls, table: Mapping) -> OnboardConfig:
        """From a table holding these keys (and perhaps others, which are not looked at)."""
        return cls(**{k: table[k] for k in SETTINGS if k in table})

    @property
    def noise_var_ft2(self) -> float:
        """The estimators' noise variance: ``noise_std_ft^2``, at least 1e-6 (a noiseless sonar)."""
        return max(float(self.noise_std_ft), 1e-3) ** 2

    def fusion_kwargs(self) -> dict:
        """The fusion's keyword options: the estimator's :meth:`map_period_options` under the user's."""
        from channel_env.onboard.estimators import estimator_class

        est = estimator_class(self.estimator)
        return {**est.map_period_options(self.fusion, self.map_period_s), **_plain(self.fusion_options)}

    def to_dict(self) -> dict:
        """Plain, writable values."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def __deepcopy__(self, memo):
        return self                      # immutable

    def __reduce__(self):                # the read-only option tables do not pickle: rebuild from values
        return _rebuild, (self.to_dict(),)


def _rebuild(values: dict) -> OnboardConfig:
    return OnboardConfig(**values)


def _plain(v):
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    return v


def _option_names(cls) -> set:
    """Keyword options the ``__init__`` chain of ``cls`` takes (a ``**options`` is forwarded to the base
    class, whose ``__init__`` rejects what is left: the estimator and fusion bases do)."""
    import inspect

    names = set()
    for k in cls.__mro__:
        init = k.__dict__.get("__init__")
        if init is None or k is object:
            continue
        params = inspect.signature(init).parameters.values()
        names |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return names - {"self"}


def check_option_names(key, cls, options, reserved) -> None:
    """Unknown option names fail at construction, not at the first use (values are checked there)."""
    allowed = _option_names(cls) - set(reserved)
    bad = sorted(set(options) - allowed, key=str)
    if bad:
        import difflib

        def hint(k):
            if k in reserved:
                return " (set by the env)"
            h = difflib.get_close_matches(str(k), allowed, n=1)
            return f" (did you mean {h[0]!r}?)" if h else ""

        msg = ", ".join(f"{k!r}{hint(k)}" for k in bad)
        raise OnboardConfigError(key, f"has unknown option(s) {msg} for {cls.__name__}; it takes {sorted(allowed)}")
