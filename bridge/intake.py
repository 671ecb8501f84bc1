"""The backseat's mail intake: navigation and sonar variables checked, paired and made soundings.

:class:`Intake` takes one exchange's navigation and sonar mail (the ``vars`` NAV_X, NAV_Y,
NAV_HEADING, NAV_SPEED, PING_DISTANCE in mm, PING_CONFIDENCE in %) and returns the soundings
``(t_mission, x_m, y_m, depth_ft, confidence)``:

* NAV_X and NAV_Y are paired by nearest stamp (:class:`bridge.navigation.NavPairer`) into the track
  :attr:`Intake.nav` (``(moos t, x, y)``, the last 256 fixes).
* PING_CONFIDENCE pairs with the PING_DISTANCE of the same stamp (else the last confidence within
  1 s, else 0); depth = distance_mm / 304.8 + ``draft_ft``, at the track position interpolated to the
  ping's stamp (none when the track does not reach it).
* A value that is not a finite double is ignored; a PING_DISTANCE outside the sonar's range
  ``range_m`` (``[sonar] min_range_m``, ``max_range_m``) is refused. Both are counted
  (:attr:`Intake.counts`: ``ignored``, ``out_of_range``) and handed to ``record(what, why, count)``; what is
  said of a bad value is clipped (:func:`bridge.safety.clip`), and the warnings on stderr are the first
  ``WARN_FIRST`` per variable, then one every ``WARN_EVERY`` (with the count), so garbage at 10 Hz
  never floods a log.

Arguments: ``vars`` (the mission's ``[vars]``), ``t0`` (a callable: the mission clock's origin in
MOOS time), ``draft_ft``, ``range_m`` ((min, max) in metres), ``seen(what, moos_t)`` (the stale-data
watch: ``"nav"`` per fix, ``"sonar"`` per ping in range), ``record``, ``name`` (for the warnings).
"""

from __future__ import annotations

import collections
import logging
import math

from bridge import safety
from bridge.navigation import NavPairer, position_at

log = logging.getLogger("bridge.backseat")

MM_PER_FT = 304.8
WARN_FIRST = 3
WARN_EVERY = 100


class Intake:
    """See the module docstring."""

    def __init__(self, vars: dict, *, t0, draft_ft: float, range_m: tuple[float, float], seen, record,
                 name: str = ""):
        self.v, self.t0, self.draft_ft = vars, t0, float(draft_ft)
        self.range_mm = (1000.0 * range_m[0], 1000.0 * range_m[1])
        self.seen, self.record, self.name = seen, record, name
        self.pairer = NavPairer()
        self.nav = collections.deque(maxlen=256)
        self.nav_heading = math.nan
        self.nav_speed = math.nan
        self._conf: dict[float, float] = {}
        self._last_conf = (-math.inf, math.nan)
        self.counts = {"ignored": 0, "out_of_range": 0}
        self._bad_per_key: collections.Counter = collections.Counter()
        self.keys = tuple(vars[k] for k in ("nav_x", "nav_y", "nav_heading", "nav_speed", "ping_distance",
                                            "ping_confidence"))

    def bad(self, key: str, why: str, count: str = "ignored") -> None:
        """Count, record and (rate-limited) warn about one bad input."""
        self.counts[count] += 1
        self._bad_per_key[key] += 1
        n = self._bad_per_key[key]
        why = safety.clip(why)
        self.record(key, why, count)
        if n <= WARN_FIRST or n % WARN_EVERY == 0:
            more = f" ({n} from {key} so far; warnings only every {WARN_EVERY}th from now)" if n >= WARN_FIRST else ""
            log.warning("%s: ignored %s (%s)%s", self.name, key, why, more)

    def take(self, mail) -> list[tuple]:
        """One exchange's mail (only the variables of ``self.keys`` are looked at) -> soundings."""
        v = self.v
        xs, ys, pings = {}, {}, []
        for m in mail:
            k = m.key
            if k not in self.keys:
                continue
            if m.data_type != "D" or not safety.finite(m.dval, m.time):
                self.bad(k, f"not a finite double: {m.value!r}")
                continue
            if k == v["nav_x"]:
                xs[m.time] = m.dval
            elif k == v["nav_y"]:
                ys[m.time] = m.dval
            elif k == v["nav_heading"]:
                self.nav_heading = m.dval
            elif k == v["nav_speed"]:
                self.nav_speed = m.dval
            elif k == v["ping_confidence"]:
                self._conf[m.time] = m.dval
                self._last_conf = (m.time, m.dval)
            elif not self.range_mm[0] <= m.dval <= self.range_mm[1]:
                lo, hi = self.range_mm
                self.bad(k, f"{m.dval:g} mm is outside the sonar's range {lo:g}-{hi:g} mm", "out_of_range")
            else:
                pings.append((m.time, m.dval))
        for fix in self.pairer.add(xs, ys):
            self.nav.append(fix)
            self.seen("nav", fix[0])
        out = []
        t0 = self.t0()
        for t, d in sorted(pings):
            conf = self._conf.pop(t, None)
            if conf is None and abs(self._last_conf[0] - t) <= 1.0:
                conf = self._last_conf[1]
            if conf is None:
                conf = 0.0
            pos = position_at(self.nav, t)
            if pos is None:
                continue
            self.seen("sonar", t)
            out.append((t - t0, pos[0], pos[1], d / MM_PER_FT + self.draft_ft, conf))
        if len(self._conf) > 256:
            self._conf.clear()
        return out
