"""Gridded depths already in memory, in numpy files or in text: arrays, ``.npy``, ``.npz``, text grids.

The array is the grid itself: row 0 is the top (start) edge, column 0 the left edge, one value per
square cell of ``cell_size_m`` metres. No resampling happens.

Arguments (through :func:`channel_env.load_bathymetry`)
* an array-like (2-D): ``cell_size_m`` is required; masked cells of a ``numpy.ma`` array are no-data.
* ``.npy``: one 2-D array (no pickles); ``cell_size_m`` is required.
* ``.npz``: the key ``depth`` (2-D) and optionally

  - ``cell_size_m`` (scalar, metres), ``datum`` (latitude, longitude), ``origin_xy_m`` (x, y of the
    outer corner of cell (0, 0) in the datum's MOOS local frame), ``rotation_deg``,
  - ``start_cells`` / ``goal_cells`` ((n, 2) row, col), ``threshold_ft``, ``name``,
  - ``nodata`` (number or numbers, added to the ``nodata`` argument),
  - ``units`` (``"ft"`` / ``"m"``) and ``positive`` (``"down"`` / ``"up"``): a declaration only;
    the arguments of the same name must agree with it (they are never silently overridden).

  A keyword argument that is not ``None`` wins over the file's key. Other keys are ignored.
  :func:`save_npz` writes a :class:`~channel_env.Bathymetry` in this layout.
* a text grid (``.csv`` / ``.txt`` / ``.xyz`` holding one grid row per line, ``fmt="grid"``):
  ``cell_size_m`` is required. ``load_bathymetry`` reads such a file as a grid without ``fmt`` when it
  has no header and every line has the same number (>= 4) of fields (:func:`read_text_grid`); three
  fields a line are read as ``x y z`` soundings unless ``fmt="grid"`` says otherwise.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from channel_env.bathymetry import Bathymetry, BathymetryError
from channel_env.loaders import _common as common

NPZ_KEYS = ("depth", "cell_size_m", "datum", "origin_xy_m", "rotation_deg", "start_cells", "goal_cells",
            "threshold_ft", "name", "nodata", "units", "positive")


def from_array(values, *, label: str, cell_size_m, units, positive, nodata, datum, start_cells, goal_cells,
               threshold_ft, name, origin_xy_m, rotation_deg, description, **_ignored) -> Bathymetry:
    """A 2-D array of depths (or elevations) -> :class:`Bathymetry`."""
    given = np.ma.getmaskarray(values) if np.ma.isMaskedArray(values) else None
    a = common.as_float_array(np.ma.getdata(values) if given is not None else values, label)
    if a.ndim != 2:
        raise BathymetryError(f"{label}: depth grid must be 2-D, got {a.ndim}-D with shape {a.shape}")
    if a.size < 2:
        raise BathymetryError(
            f"{label}: depth grid is empty or a single cell (shape {a.shape}); need >= 2 cells")
    cs = common.check_cell_size(cell_size_m, label, "an array of depths")
    mask = common.nodata_mask(a, common.nodata_list(nodata), label, given=given)
    d = common.to_depth_ft(np.where(mask, np.nan, a), units, positive)
    return common.build(common.land_to_nan(d), label=label, cell_size_m=cs, start_cells=start_cells,
                   goal_cells=goal_cells, datum=datum, origin_xy_m=origin_xy_m, rotation_deg=rotation_deg,
                   threshold_ft=threshold_ft, name=name, description=description)


def _readable(path, kind: str, exc: Exception):
    return BathymetryError(f"file '{path}' is not a readable {kind} file (corrupt or another format?): {exc}")


def load_npy(path, *, label: str, **kw) -> Bathymetry:
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise _readable(path, ".npy", e) from e
    if isinstance(a, np.lib.npyio.NpzFile):
        a.close()
        raise BathymetryError(f"file '{path}' is an .npz archive, not a .npy array; rename it to .npz")
    return from_array(a, label=label, **kw)


def _scalar(v):
    v = np.asarray(v)
    return v.item() if v.ndim == 0 else v.tolist()


def load_npz(path, *, label: str, **kw) -> Bathymetry:
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise BathymetryError(
                    f"file '{path}' is a .npy array, not an .npz archive; rename it to .npy")
            files = {k: z[k] for k in z.files if k in NPZ_KEYS}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        if isinstance(e, BathymetryError):
            raise
        raise _readable(path, ".npz", e) from e
    if "depth" not in files:
        raise BathymetryError(
            f"file '{path}': .npz has no 'depth' array (known keys: {sorted(files) or 'none'})")
    for key in ("units", "positive"):
        if key in files:
            declared = str(_scalar(files[key]))
            if declared != kw[key]:
                raise BathymetryError(
                    f"file '{path}' declares {key}={declared!r} but {key}={kw[key]!r} was passed; "
                    f"pass {key}={declared!r}")
    for key in ("cell_size_m", "datum", "origin_xy_m", "rotation_deg", "start_cells", "goal_cells",
                "threshold_ft", "name"):
        if kw.get(key) is None and key in files:
            kw[key] = _scalar(files[key])
    if "nodata" in files:
        kw["nodata"] = common.nodata_list(kw["nodata"]) + common.nodata_list(files["nodata"])
    kw["name"] = Path(path).stem if kw.get("name") is None else str(kw["name"])
    return from_array(files["depth"], label=label, **kw)


def save_npz(bathy: Bathymetry, path: str | os.PathLike) -> None:
    """Write ``bathy`` as an ``.npz`` that :func:`channel_env.load_bathymetry` reads back unchanged."""
    np.savez_compressed(
        path, depth=bathy.depth_ft, cell_size_m=bathy.cell_size_m, datum=np.array(bathy.datum),
        origin_xy_m=np.array(bathy.origin_xy_m), rotation_deg=bathy.rotation_deg,
        start_cells=bathy.start_cells, goal_cells=bathy.goal_cells, threshold_ft=bathy.threshold_ft,
        name=bathy.name, nodata=np.nan, units="ft", positive="down")


def read_text_grid(path, *, require: bool = False) -> np.ndarray | None:
    """A text file of one grid row per line -> 2-D float array; None when it does not look like one.

    It looks like one when no line (blank lines and ``#`` comments aside) has a field that is not a
    number (``nan`` counts as a number) and every line has the same number of fields, at least 4.
    ``require=True`` (``fmt="grid"``): any equal field count is accepted and a mismatch is an error.
    """
    from channel_env.loaders.soundings import text_records

    label = f"file '{path}'"
    try:
        records = text_records(path, "a text grid")
    except BathymetryError:
        if not require:
            return None  # not text: the soundings reader reports it
        raise
    rows = []
    for lineno, s, fields in records:
        try:
            vals = [float(v) for v in fields]
        except ValueError:
            if require:
                raise BathymetryError(f"{label}, line {lineno}: a grid holds numbers only ({s[:60]!r})") from None
            return None
        if rows and len(vals) != len(rows[0]):
            if require:
                raise BathymetryError(f"{label}, line {lineno}: {len(vals)} values where the grid's first row "
                                      f"has {len(rows[0])}")
            return None
        rows.append(vals)
    if not rows:
        if not require:
            return None
        raise BathymetryError(f"{label} holds no data (empty file?)")
    if not require and len(rows[0]) < 4:
        return None
    return np.array(rows, dtype=np.float64)


def load_text_grid(path, *, label: str, **kw) -> Bathymetry:
    """``fmt="grid"``: a text grid, row 0 the top edge (see the module docstring)."""
    return from_array(read_text_grid(path, require=True), label=label, **kw)
