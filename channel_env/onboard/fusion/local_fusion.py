"""MDKC's fusion restricted to where the estimates differ from their far field: cost linear in the data.

What it is: on a large map most cells are far from any sounding, and there every estimate ``j`` holds a
constant variance ``c_j`` (its prior, or a consensus of priors) and the same depth as the own estimate.
Where that holds over a whole neighbourhood, the fused precision is locally ``(sum_j w_j / c_j) C^-1``,
so the fused variance is ``1 / sum_j (w_j / c_j)`` and the fused depth the own one: the closed form.
The structured fusion (:mod:`~channel_env.onboard.fusion.kernel_precision`) then only has to run on
rectangles around the *active* cells (any estimate's variance off its far-field constant by more than
``ACTIVE_RTOL`` = 1e-3 relative, or its depth off the own one by more than ``ACTIVE_ATOL_FT`` = 1e-6 ft),
each widened by ``halo`` cells; its values are kept within ``halo / 2`` cells of an active cell (the
core) and the rest of the map takes the closed form. (GP estimates leave their prior by 1e-3 only a
few cells from a sounding, and by less than 1e-20 beyond 5 cells; so the core holds every cell whose
estimates differ measurably, and the rectangles' edges, and the banded factor's own ~1e-5 noise, never
reach the result: the active set does not grow from one iteration to the next.)

The truncation rule: ``halo`` is the distance at which the correlation's inverse falls to 1e-8 of its
diagonal: 10 cells for the authors' kernel on 20 m cells (``ks h^2 = 2``). Measured on the test's map
(150 x 140 cells, four patches of data), depth error against the whole-map fusion by halo (rectangles
not grown): 1e-2 ft at 2 cells, 3e-7 ft at 4, 1e-11 ft from 6 on. Rectangles are grown to
multiples of ``QUANTUM`` (32) cells so their structures (:func:`kernel_precision`, cached) are reused;
overlapping rectangles are merged. Measured against the fusion of the whole map: depth within 1e-9 ft;
variances differ by up to 2e-5 relative, the banded factor's own error (its strips lie differently in a
rectangle than in the whole map; both are within 1e-4 of the textbook dense fusion, which the tests
assert). Where the active rectangles would cover more than half the map, on maps of at most
``MIN_CELLS`` (10,000: every built-in and random map, so their results stay bit for bit), or where the
lattice needs the dense fusion (the nugget), the whole map is fused as before.

Arguments (:func:`fuse_local`): ``kp`` (the whole map's :class:`KernelPrecision`), ``z``, ``var``
(k, m), ``w`` (k,), the factory ``sub(shape)`` giving a rectangle's KernelPrecision, ``halo``
(:func:`fusion_halo`), ``rtol``, ``within`` (a mask the active cells are restricted to). Between
rounds MDKC fuses again only where some input changed (:mod:`~channel_env.onboard.fusion.round_reuse`).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from scipy import ndimage

#: A cell is active where some estimate's variance is off its far-field constant by this, relative (above
#: the banded diagonal's own error, ~1e-5, so a fused rectangle's interior does not count as data)...
ACTIVE_RTOL = 1e-3
#: ... or its depth off the own estimate's by this many feet.
ACTIVE_ATOL_FT = 1e-6
#: Rectangles are grown to multiples of this many cells (their structures are cached and reused).
QUANTUM = 16
#: Above this fraction of the map in rectangles, the whole map is fused.
MAX_FRACTION = 0.5
#: The rectangles' structures kept (least recently used first out) up to this many cells in all: a
#: structure holds its grid axes' inverses (a few kB a grid row), shared by the vehicles.
CACHE_CELLS = 100_000
_CACHE: OrderedDict = OrderedDict()

#: Maps of at most this many cells are always fused whole (every built-in and random map: their
#: committed results stay bit for bit; a whole fusion costs at most ~0.1 s there).
MIN_CELLS = 10_000


def fusion_halo(kh2: float, tol: float = 1e-8) -> int:
    """The distance (cells) at which the 1-D factor of ``C^-1`` (kernel ``exp(-kh2 k^2)`` between cells
    ``k`` apart) falls to ``tol`` of its diagonal; at least 6 cells."""
    n = 161
    i = np.arange(n)
    Ai = np.linalg.inv(np.exp(-kh2 * (i[:, None] - i[None, :]) ** 2.0))
    rel = np.abs(Ai[n // 2, n // 2:]) / Ai[n // 2, n // 2]
    d = next((h for h in range(1, len(rel)) if rel[h] <= tol), n)
    return max(6, d)


def far_field(var: np.ndarray) -> np.ndarray:
    """Each estimate's most common variance among a few probe cells (its far-field constant), (k,)."""
    m = var.shape[1]
    probes = var[:, np.unique(np.linspace(0, m - 1, 9).astype(int))]            # (k, p)
    counts = np.stack([(var == probes[:, [p]]).sum(1) for p in range(probes.shape[1])], axis=1)
    return probes[np.arange(var.shape[0]), counts.argmax(1)]


def rectangles(active: np.ndarray, halo: int, quantum: int = QUANTUM) -> list[tuple[int, int, int, int]]:
    """Disjoint ``(r0, r1, c0, c1)`` rectangles covering the active cells widened by ``halo``, grown to
    multiples of ``quantum`` (clipped at the map edge), overlapping ones merged."""
    rows, cols = active.shape
    lab, _ = ndimage.label(active, np.ones((3, 3), bool))
    boxes = []
    for sl in ndimage.find_objects(lab):
        r0, r1 = sl[0].start - halo, sl[0].stop + halo
        c0, c1 = sl[1].start - halo, sl[1].stop + halo
        boxes.append([r0, r1, c0, c1])
    def grow(b):
        r0, r1, c0, c1 = b
        hr = quantum * math.ceil((r1 - r0) / quantum) - (r1 - r0)
        hc = quantum * math.ceil((c1 - c0) / quantum) - (c1 - c0)
        r0, r1 = r0 - hr // 2, r1 + hr - hr // 2
        c0, c1 = c0 - hc // 2, c1 + hc - hc // 2
        if r0 < 0:
            r0, r1 = 0, r1 - r0
        if r1 > rows:
            r0, r1 = max(0, r0 - (r1 - rows)), rows
        if c0 < 0:
            c0, c1 = 0, c1 - c0
        if c1 > cols:
            c0, c1 = max(0, c0 - (c1 - cols)), cols
        return [r0, r1, c0, c1]
    boxes = [grow(b) for b in boxes]
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                if a[0] < b[1] and b[0] < a[1] and a[2] < b[3] and b[2] < a[3]:
                    boxes[i] = grow([min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])])
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return [tuple(b) for b in boxes]


def cached(key, shape, build):
    """``build()`` for a rectangle, cached under ``key`` (LRU, at most ``CACHE_CELLS`` cells in all)."""
    kp = _CACHE.get(key)
    if kp is not None:
        _CACHE.move_to_end(key)
        return kp
    kp = build()
    _CACHE[key] = kp
    while len(_CACHE) > 1 and sum(k.m for k in _CACHE.values()) > CACHE_CELLS:
        _CACHE.popitem(last=False)
    return kp


def fuse_local(kp, z, var, w, sub, halo: int, rtol: float = 1e-10, within=None):
    """One MDKC fusion (as :meth:`KernelPrecision.fuse`), the structured solve only on the active
    rectangles; ``sub((rows, cols))`` gives a rectangle's KernelPrecision. ``within`` ((rows, cols)
    bool, optional): only the active cells there count (the result is then right only on the cells
    further than ``halo`` inside it; :mod:`~channel_env.onboard.fusion.round_reuse`)."""
    z = np.asarray(z, float)
    var = np.maximum(np.asarray(var, float), 1e-12)
    w = np.asarray(w, float)
    if kp.dense or var.shape[0] < 2 or kp.m <= MIN_CELLS:
        return kp.fuse(z, var, w, rtol=rtol)
    rows, cols = kp.shape
    c = far_field(var)
    active = ((np.abs(var - c[:, None]) > ACTIVE_RTOL * c[:, None]).any(0)
              | (np.abs(z[1:] - z[0]) > ACTIVE_ATOL_FT).any(0)).reshape(rows, cols)
    if within is not None:
        active &= within
    boxes = rectangles(active, halo) if active.any() else []
    if sum((b[1] - b[0]) * (b[3] - b[2]) for b in boxes) > MAX_FRACTION * rows * cols:
        return kp.fuse(z, var, w, rtol=rtol)
    z_new = z[0].copy()
    v_new = np.full(rows * cols, min(1.0 / float(np.sum(w / c)), float(c[0])))
    zg, vg = z.reshape(-1, rows, cols), var.reshape(-1, rows, cols)
    zn, vn = z_new.reshape(rows, cols), v_new.reshape(rows, cols)
    # the fused values are kept within ``halo // 2`` cells of an active cell (the core); beyond, the
    # closed form (the rectangles' edges, and the banded factor's own 1e-5 noise, stay out of the result)
    core = ndimage.binary_dilation(active, np.ones((3, 3), bool), iterations=max(1, halo // 2))
    for r0, r1, c0, c1 in boxes:
        zb, vb = kp_fuse_box(sub((r1 - r0, c1 - c0)), zg[:, r0:r1, c0:c1], vg[:, r0:r1, c0:c1], w, rtol)
        keep = core[r0:r1, c0:c1]
        zn[r0:r1, c0:c1][keep] = zb[keep]
        vn[r0:r1, c0:c1][keep] = vb[keep]
    return z_new, np.minimum(v_new, var[0])


def kp_fuse_box(kpb, zb, vb, w, rtol):
    k, r, c = zb.shape
    zf, vf = kpb.fuse(zb.reshape(k, r * c), vb.reshape(k, r * c), w, rtol=rtol)
    return zf.reshape(r, c), vf.reshape(r, c)
