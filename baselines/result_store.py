"""The benchmark's output folder: :class:`ResultStore` (``results.csv`` + ``channels.jsonl`` + ``errors.jsonl``).

The files, resuming, the lock and the columns are described in :mod:`baselines.execute`'s docstring
(the runner that writes them); this module holds their layout (:data:`COLUMNS`, :data:`LEGACY_COLUMNS`,
:func:`key_of`, :func:`parse_row`) and the durable writes (``flush`` + ``fsync`` per row, torn tails cut
on open).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import time

COLUMNS = ("scenario", "policy", "vehicles", "run", "seed", "found", "valid", "mission_time_s", "timed_out",
           "time_on_channel_frac", "distance_m", "messages", "bytes", "lower_bound_s", "bound_s", "oracle_s",
           "wall_s")
#: The columns before ``bound_s`` and ``oracle_s`` (2026-12-22): still read.
LEGACY_COLUMNS = tuple(c for c in COLUMNS if c not in ("bound_s", "oracle_s"))
_INT_COLS = ("vehicles", "run", "seed", "messages", "bytes")
_BOOL_COLS = ("found", "valid", "timed_out")
_FLOAT_COLS = ("mission_time_s", "time_on_channel_frac", "distance_m", "lower_bound_s", "bound_s", "oracle_s",
               "wall_s")


def key_of(d) -> tuple:
    return (str(d["scenario"]), str(d["policy"]), int(d["vehicles"]), int(d["run"]))

def _fmt(v) -> str:
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parse_row(raw: dict) -> dict:
    """A ``results.csv`` row (strings) -> typed values."""
    out = dict(raw)
    for k in _INT_COLS:
        out[k] = int(raw[k])
    for k in _BOOL_COLS:
        out[k] = raw[k] == "True"
    for k in _FLOAT_COLS:
        out[k] = float(raw[k]) if k in raw else math.nan  # a legacy file lacks bound_s / oracle_s
    return out


def _fsync(f):
    f.flush()
    os.fsync(f.fileno())


def _cut_torn_tail(path):
    """Drop a partial last line (a crash mid-write)."""
    if not os.path.exists(path):
        return
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


class ResultStore:
    """``results.csv`` + ``channels.jsonl`` of one output folder; see the module docstring."""

    def __init__(self, out):
        self.out = os.fspath(out)
        os.makedirs(self.out, exist_ok=True)
        self.csv_path = os.path.join(self.out, "results.csv")
        self.jsonl_path = os.path.join(self.out, "channels.jsonl")
        self.err_path = os.path.join(self.out, "errors.jsonl")
        self._lock = None

    # -- reading
    def read_rows(self) -> list[dict]:
        """Typed rows in file order (first row of a key wins, if a file was edited by hand)."""
        if not os.path.exists(self.csv_path):
            return []
        with open(self.csv_path, newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None:
                return []
            if tuple(reader.fieldnames) not in (COLUMNS, LEGACY_COLUMNS):
                raise ValueError(f"{self.csv_path} has columns {reader.fieldnames}, expected {list(COLUMNS)}; "
                                 "use a new --out")
            rows, seen = [], set()
            for raw in reader:
                if None in raw.values() or None in raw:
                    continue  # a short or long line
                row = parse_row(raw)
                if key_of(row) not in seen:
                    seen.add(key_of(row))
                    rows.append(row)
            return rows

    def _legacy(self) -> bool:
        with open(self.csv_path, newline="") as f:
            return tuple(next(csv.reader(f), ())) == LEGACY_COLUMNS

    def read_channels(self) -> dict:
        out = {}
        if os.path.exists(self.jsonl_path):
            with open(self.jsonl_path) as f:
                for line in f:
                    with contextlib.suppress(json.JSONDecodeError, KeyError, TypeError, ValueError):
                        rec = json.loads(line)
                        out[key_of(rec)] = rec
        return out

    # -- writing
    def open(self) -> set:
        """Lock the folder, repair torn tails, compact channels.jsonl; returns the finished keys."""
        lock_path = os.path.join(self.out, ".lock")
        self._lock = open(lock_path, "w")  # noqa: SIM115
        try:
            import fcntl

            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.fstat(self._lock.fileno()).st_ino != os.stat(lock_path).st_ino:
                raise OSError("the lock file was removed by a finishing run")  # another has it now
        except ImportError:
            pass
        except OSError:
            self._lock.close()
            self._lock = None
            raise RuntimeError(f"another benchmark is writing to {self.out}") from None
        _cut_torn_tail(self.csv_path)
        _cut_torn_tail(self.jsonl_path)
        rows = self.read_rows()
        if rows and self._legacy():  # resuming into a file without bound_s / oracle_s: add them (NaN)
            tmp = self.csv_path + ".tmp"
            with open(tmp, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(COLUMNS)
                w.writerows([_fmt(r[c]) for c in COLUMNS] for r in rows)
                _fsync(f)
            os.replace(tmp, self.csv_path)
        done = {key_of(r) for r in rows}
        chans = self.read_channels()
        keep = [chans[k] for k in (key_of(r) for r in rows) if k in chans]
        if os.path.exists(self.jsonl_path):  # drop torn, duplicate and orphan lines
            tmp = self.jsonl_path + ".tmp"
            with open(tmp, "w") as f:
                f.writelines(json.dumps(r) + "\n" for r in keep)
                _fsync(f)
            os.replace(tmp, self.jsonl_path)
        if not os.path.exists(self.csv_path) or os.path.getsize(self.csv_path) == 0:
            with open(self.csv_path, "w", newline="") as f:
                csv.writer(f).writerow(COLUMNS)
                _fsync(f)
        self._done = done
        return set(done)

    def append(self, row: dict, rec: dict) -> bool:
        """Write one finished run (channel line first, then the csv row); False if its key has a row."""
        k = key_of(row)
        if k in self._done:
            return False
        with open(self.jsonl_path, "a") as f:
            f.write(json.dumps(rec) + "\n")
            _fsync(f)
        with open(self.csv_path, "a", newline="") as f:
            csv.writer(f).writerow([_fmt(row[c]) for c in COLUMNS])
            _fsync(f)
        self._done.add(k)
        return True

    def error(self, task: dict, tb: str):
        with open(self.err_path, "a") as f:
            f.write(json.dumps({"key": list(key_of(task)), "seed": task["seed"], "error": tb,
                                "time": time.strftime("%Y-%m-%dT%H:%M:%S")}) + "\n")
            _fsync(f)

    def close(self):
        """Release the lock and remove the lock file (a finished folder holds none)."""
        if self._lock is not None:
            with contextlib.suppress(FileNotFoundError):
                os.remove(os.path.join(self.out, ".lock"))
            self._lock.close()
            self._lock = None
