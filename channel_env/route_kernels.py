"""The compiled searches behind :mod:`channel_env.routes` and :mod:`channel_env.grid` (numba, on first use).

Plain-Python kernels compiled by :func:`kernels` (``njit(cache=True)``: compiled once, then loaded from
numba's disk cache; importing this module does not import numba):

* :func:`_backward_search_py`: Dial's bucket queue from goal states (``RouteGraph.cost_to_go``);
* :func:`_nearest_many_py`: A* from many states to the nearest cell of goal sets (``RouteGraph.nearest_many``);
* :func:`_dijkstra_py`: scipy's Dijkstra bit for bit, predecessors included (:func:`least_cost_tree`,
  behind ``grid.cheapest_path`` and ``grid.shortest_path``);
* the binary heap the last two share (:func:`_heap_push_py`, :func:`_heap_pop_py`).
"""

from __future__ import annotations

import numpy as np


def _backward_search_py(indptr, indices, data, width, ring, goals, init, targets, limit):
    """Shortest distances over the CSR graph ``(indptr, indices, data)`` from ``goals`` at distances
    ``init`` (a goal listed twice keeps its last distance): ``(n,)``, inf beyond ``limit`` or unreached.
    With ``targets`` non-empty the search stops once every target is settled (then only the targets'
    values, and those below them, are final).

    Dial's bucket queue: bucket ``k`` holds the labels in ``[k width, (k + 1) width)``, ``width`` a power
    of two (exact scaling) at most the least edge weight, so a label in the lowest non-empty bucket can no longer improve (any other
    route to it adds an edge of at least ``width`` to a label at least as large) and the buckets are
    settled in order, each in any order. Every label is ``d[u] + w`` of its best predecessor, the value
    any label-setting search gives (the least, over routes, of the sums taken from the goal outward), so
    the distances are bit for bit those of ``scipy.sparse.csgraph.dijkstra`` on the same graph. The
    buckets form a ring of ``ring`` lists, a power of two above ``max weight / width + 1`` (the labels
    pending always lie within that span of the bucket being settled); the goals enter in order of their
    distance."""
    n = indptr.size - 1
    d = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    inv = 1.0 / width
    mask = ring - 1
    head = np.full(ring, -1, dtype=np.int64)
    cap = indices.size + goals.size + 1  # entries: each goal once, each edge relaxed at most once
    nxt = np.empty(cap, dtype=np.int64)
    node = np.empty(cap, dtype=np.int64)
    used = 0
    for j in range(goals.size):  # the last distance of a goal listed twice
        d[goals[j]] = init[j] if init[j] <= limit else np.inf
    same = True
    for j in range(1, init.size):
        if init[j] != init[0]:
            same = False
            break
    order = np.arange(init.size) if same else np.argsort(init, kind="mergesort")
    gi = 0
    start = np.zeros(n, dtype=np.bool_)
    pending = 0  # entries in the ring
    cur = 0
    left = 0
    for t in targets:
        if not done[t]:
            done[t] = True  # (reset below: marks each target once)
            left += 1
    for t in targets:
        done[t] = False
    while True:
        if pending == 0:  # jump to the next goal's bucket
            while gi < order.size:
                g = goals[order[gi]]
                if init[order[gi]] == d[g] and not start[g] and d[g] <= limit:
                    break
                gi += 1
            if gi >= order.size:
                break
            cur = int(init[order[gi]] * inv)
        if cur * width > limit:
            break
        if left > 0:  # every target whose label is in a bucket below or at this one is final
            stop = True
            for t in targets:
                if not done[t] and not d[t] < (cur + 1) * width:
                    stop = False
                    break
            if stop:
                break
        while gi < order.size and int(init[order[gi]] * inv) <= cur:  # the goals of this bucket enter
            j = order[gi]
            g = goals[j]
            gi += 1
            if init[j] == d[g] and not start[g] and d[g] <= limit:
                start[g] = True
                b = cur & mask
                node[used] = g
                nxt[used] = head[b]
                head[b] = used
                used += 1
                pending += 1
        b = cur & mask
        while head[b] >= 0:
            k = head[b]
            head[b] = nxt[k]
            pending -= 1
            u = node[k]
            if done[u]:
                continue
            done[u] = True
            du = d[u]
            for e in range(indptr[u], indptr[u + 1]):
                v = indices[e]
                nd = du + data[e]
                if nd < d[v] and nd <= limit and not done[v]:
                    d[v] = nd
                    bv = int(nd * inv) & mask
                    node[used] = v
                    nxt[used] = head[bv]
                    head[bv] = used
                    used += 1
                    pending += 1
        cur += 1
    return d


def _heap_push_py(hk, hv, size, key, val):
    """Push ``(key, val)`` onto the binary heap ``hk``/``hv`` of ``size`` entries; returns the new size.
    The heap pops the least key first, and among equal keys the largest ``val`` (the order of
    ``scipy.sparse.csgraph.dijkstra``'s queue, which :func:`_dijkstra_py` follows)."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] < key or (hk[p] == key and hv[p] >= val):
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hv[i] = val
    return size + 1


def _heap_pop_py(hk, hv, size):
    """Pop the first entry of the heap (:func:`_heap_push_py`'s order); returns ``(val, new size)``."""
    top = hv[0]
    size -= 1
    if size > 0:
        lk, lv = hk[size], hv[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and (hk[c + 1] < hk[c] or (hk[c + 1] == hk[c] and hv[c + 1] > hv[c])):
                c += 1
            if lk < hk[c] or (lk == hk[c] and lv >= hv[c]):
                break
            hk[i] = hk[c]
            hv[i] = hv[c]
            i = c
        hk[i] = lk
        hv[i] = lv
    return top, size


def _dijkstra_py(indptr, indices, data, source):
    """``(dist, pred)`` from ``source`` over the CSR graph ``(indptr, indices, data)`` (weights > 0):
    ``scipy.sparse.csgraph.dijkstra(graph, indices=source, return_predecessors=True)`` bit for bit,
    predecessors included (``-9999`` where none): the same label-setting search, its queue popping the
    least distance and, among equal distances, the largest node first, as scipy's does (checked against
    it on tie-heavy graphs in ``tests/test_routes.py``), and a label replaced only by a strictly smaller one."""
    n = indptr.size - 1
    d = np.full(n, np.inf)
    pred = np.full(n, -9999, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    hk = np.empty(indices.size + 1)
    hv = np.empty(indices.size + 1, dtype=np.int64)
    d[source] = 0.0
    size = _heap_push(hk, hv, 0, 0.0, source)
    while size > 0:
        u, size = _heap_pop(hk, hv, size)
        if done[u]:
            continue
        done[u] = True
        du = d[u]
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            nd = du + data[e]
            if not done[v] and nd < d[v]:
                d[v] = nd
                pred[v] = u
                size = _heap_push(hk, hv, size, nd, v)
    return d, pred


def least_cost_tree(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, source: int):
    """:func:`_dijkstra_py`, compiled: ``(dist, pred)`` of a CSR graph from one source (int64 ``indptr`` and
    ``indices``, float64 ``data``, every weight > 0), equal to scipy's Dijkstra, predecessors included."""
    kernels()
    return _dijkstra(indptr, indices, data, int(source))


def _octile_bound_py(cell, cols, grow, gcol, lo, hi):
    """The octile distance (cells) from ``cell`` to the nearest of the goal cells ``lo .. hi - 1``, times
    ``1 - 1e-9`` (a lower bound that rounding never lifts above a route's length)."""
    r0, c0 = cell // cols, cell % cols
    best = np.inf
    for j in range(lo, hi):
        dr, dc = abs(grow[j] - r0), abs(gcol[j] - c0)
        o = max(dr, dc) + 0.41421356237309503 * min(dr, dc)
        if o < best:
            best = o
    return best * (1.0 - 1e-9)


def _nearest_many_py(child, step, cols, at, sets, which):
    """:meth:`RouteGraph.nearest_many`'s loop: for each start ``at[q]`` and set ``which[q, g]``, an A*
    search forward over the move graph (``child``, ``step``; a binary heap keyed on the route so far plus
    :func:`_octile_bound_py` to the set's cells, a lower bound of any route there since a move to an
    8-neighbour costs at least its octile length, and a consistent one), stopped at the first state popped
    on a goal cell: its label is the least route to the set. Labels and bounds of earlier searches are told
    apart by stamps, so no array is cleared between searches."""
    n, na = child.shape
    n_cells = n // 8
    Q, G = which.shape
    M = sets.shape[0]
    out = np.full((Q, G), np.inf)
    wanted = np.zeros(M, dtype=np.bool_)
    for q in range(Q):
        for g in range(G):
            if which[q, g] >= 0:
                wanted[which[q, g]] = True
    gptr = np.zeros(M + 1, dtype=np.int64)  # the goal cells of each set asked for
    for m in range(M):
        cnt = 0
        if wanted[m]:
            for c in range(n_cells):
                if sets[m, c]:
                    cnt += 1
        gptr[m + 1] = gptr[m] + cnt
    grow = np.empty(gptr[M], dtype=np.int64)
    gcol = np.empty(gptr[M], dtype=np.int64)
    for m in range(M):
        j = gptr[m]
        if wanted[m]:
            for c in range(n_cells):
                if sets[m, c]:
                    grow[j] = c // cols
                    gcol[j] = c % cols
                    j += 1
    d = np.empty(n)
    seen = np.full(n, -1, dtype=np.int64)
    done = np.full(n, -1, dtype=np.int64)
    hval = np.empty(n_cells)
    hseen = np.full(n_cells, -1, dtype=np.int64)
    hk = np.empty(n * na + 1)
    hv = np.empty(n * na + 1, dtype=np.int64)
    sid = -1
    for q in range(Q):
        s = at[q]
        for g in range(G):
            m = which[q, g]
            if m < 0 or gptr[m + 1] == gptr[m]:
                continue
            sid += 1
            lo, hi = gptr[m], gptr[m + 1]
            d[s] = 0.0
            seen[s] = sid
            hseen[s >> 3] = sid
            hval[s >> 3] = _octile_bound(s >> 3, cols, grow, gcol, lo, hi)
            size = _heap_push(hk, hv, 0, hval[s >> 3], s)
            while size > 0:
                u, size = _heap_pop(hk, hv, size)
                if done[u] == sid:
                    continue
                done[u] = sid
                du = d[u]
                if sets[m, u >> 3]:
                    out[q, g] = du
                    break
                for a in range(na):
                    w = child[u, a]
                    if w < 0 or done[w] == sid:
                        continue
                    nw = du + step[u, a]
                    if seen[w] == sid and nw >= d[w]:
                        continue
                    seen[w] = sid
                    d[w] = nw
                    cw = w >> 3
                    if hseen[cw] != sid:
                        hseen[cw] = sid
                        hval[cw] = _octile_bound(cw, cols, grow, gcol, lo, hi)
                    size = _heap_push(hk, hv, size, nw + hval[cw], w)
    return out


_heap_push, _heap_pop, _octile_bound = _heap_push_py, _heap_pop_py, _octile_bound_py  # compiled in kernels
_backward_search = _nearest_many = _dijkstra = None  # compiled on first use (:func:`kernels`): importing numba costs


def kernels():
    """Compile the searches once (numba, cached on disk); importing this module does not import numba."""
    global _backward_search, _nearest_many, _heap_push, _heap_pop, _octile_bound, _dijkstra
    if _nearest_many is None:
        from numba import njit

        _heap_push, _heap_pop, _octile_bound = (njit(cache=True, nogil=True)(f) for f in (_heap_push_py, _heap_pop_py,
                                                                                         _octile_bound_py))
        _backward_search = njit(cache=True, nogil=True)(_backward_search_py)
        _nearest_many = njit(cache=True, nogil=True)(_nearest_many_py)
        _dijkstra = njit(cache=True, nogil=True)(_dijkstra_py)
    return _backward_search, _nearest_many
