"""Component labels and Manhattan distance transforms of a grid's cells, the two
``scipy.ndimage`` operations the claim draw and reachability use, without importing
``scipy.ndimage`` (about 0.5 s of every process's start: it pulls in scipy.special
and scipy.fft). The answers are exactly ndimage's (tested against it). Labels come
from the compiled flood fill (``_grid.label``); without it, from scipy.sparse.csgraph,
imported only then (another 0.4 s of a process's start).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vah import native

_native: Any = native.load("vah.world._grid")

_EDGES: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _edges(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The 4-neighbour edges (a, b) of a height x width rectangle (row-major ids)."""
    key = (height, width)
    e = _EDGES.get(key)
    if e is None:
        ids = np.arange(height * width).reshape(height, width)
        a = np.concatenate([ids[:, :-1].ravel(), ids[:-1, :].ravel()])
        b = np.concatenate([ids[:, 1:].ravel(), ids[1:, :].ravel()])
        e = _EDGES[key] = (a, b)
    return e


def label(free: np.ndarray) -> tuple[np.ndarray, int]:
    """``scipy.ndimage.label(free)`` for a 2-D boolean array (4-connectivity): labels
    1..k numbered in raster order of each component's first cell, 0 off ``free``;
    returns (labels of the same shape, k)."""
    h, w = free.shape
    if _native is not None:
        buf, k = _native.label(np.ascontiguousarray(free, dtype=np.bool_).tobytes(), h, w)
        return np.frombuffer(buf, dtype=np.int32).reshape(h, w).copy(), k
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    flat = free.ravel()
    idx = np.flatnonzero(flat)
    out = np.zeros(h * w, dtype=np.int32)
    if len(idx) == 0:
        return out.reshape(h, w), 0
    a, b = _edges(h, w)
    keep = flat[a] & flat[b]  # edges between free cells
    n = h * w
    g = csr_matrix((np.ones(int(keep.sum()), dtype=np.int8), (a[keep], b[keep])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    c = comp[idx]
    uniq, first = np.unique(c, return_index=True)
    rank = np.empty(len(uniq), dtype=np.int32)
    rank[np.argsort(first, kind="stable")] = np.arange(1, len(uniq) + 1, dtype=np.int32)
    out[idx] = rank[np.searchsorted(uniq, c)]
    return out.reshape(h, w), len(uniq)


def manhattan(zero: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.distance_transform_cdt(a, metric="taxicab")`` where ``zero`` marks
    the zero elements of ``a``: the L1 distance of every cell to the nearest zero cell
    (two exact 1-D passes, rows then columns; -1 everywhere when there is no zero,
    as ndimage returns)."""
    h, w = zero.shape
    if not zero.any():
        return np.full((h, w), -1, dtype=np.int64)
    big = h + w + 1
    d = np.where(zero, 0, big).astype(np.int64)
    for x in range(1, w):  # along each row, forward then backward
        np.minimum(d[:, x], d[:, x - 1] + 1, out=d[:, x])
    for x in range(w - 2, -1, -1):
        np.minimum(d[:, x], d[:, x + 1] + 1, out=d[:, x])
    for y in range(1, h):  # then along each column
        np.minimum(d[y], d[y - 1] + 1, out=d[y])
    for y in range(h - 2, -1, -1):
        np.minimum(d[y], d[y + 1] + 1, out=d[y])
    return d
