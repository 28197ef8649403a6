"""Which cells a robot observes from a cell (paper, Problem Formulation / Environment).

A robot at p observes c when ||c - p||_inf <= rho and every cell strictly between
p and c on the Bresenham line from p to c is free in the ground truth (SPEC.md /
Sensing). Claimed cells and robots never block sight. The tables are built once per
(grid, rho) and cached: scans run every step for every robot.
"""

from __future__ import annotations

import numpy as np

from vah.world.grid import Cell, Grid


def bresenham(a: Cell, b: Cell) -> list[Cell]:
    """Cells of the Bresenham line from a to b, both ends included."""
    (x0, y0), (x1, y1) = a, b
    dx, dy = abs(x1 - x0), -abs(y1 - y0)
    sx = 1 if x0 < x1 else -1
    sy = 1 if y0 < y1 else -1
    err = dx + dy
    out = [(x0, y0)]
    while (x0, y0) != (x1, y1):
        e2 = 2 * err
        if e2 >= dy:
            err += dy
            x0 += sx
        if e2 <= dx:
            err += dx
            y0 += sy
        out.append((x0, y0))
    return out


class Visibility:
    """``seen[p]``: free cells observed from free cell p (p included);
    ``seen_by[c]``: free cells from which c is observed (Bresenham is not symmetric)."""

    __slots__ = ("grid", "rho", "seen", "seen_by", "seen_sets")

    def __init__(self, grid: Grid, rho: int) -> None:
        self.grid, self.rho = grid, rho
        w, h = grid.width, grid.height
        # Bresenham lines are translation invariant: one line per offset, tested for
        # every cell at once (numpy); the tables are those of the per-cell scan, in its
        # order (seen[p] by row then column, seen_by[c] by increasing p)
        free = (np.frombuffer(grid.blocked, dtype=np.uint8) == 0).reshape(h, w)

        def shifted(dx: int, dy: int) -> np.ndarray:
            """free[y + dy, x + dx] for every (y, x); False outside the grid."""
            out = np.zeros((h, w), dtype=bool)
            ys, yd = (
                (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
            )
            xs, xd = (
                (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
            )
            out[ys, xs] = free[yd, xd]
            return out

        offsets = [(dx, dy) for dy in range(-rho, rho + 1) for dx in range(-rho, rho + 1)]
        masks = []
        for dx, dy in offsets:
            m = free & shifted(dx, dy)
            for x, y in bresenham((0, 0), (dx, dy))[1:-1]:
                m &= shifted(x, y)
            masks.append(m.ravel())
        hit = np.stack(masks, axis=1)  # (cells, offsets), row-major: p, then offset order
        ps, ks = np.nonzero(hit)
        step = np.array([dy * w + dx for dx, dy in offsets], dtype=np.int64)
        cs = ps + step[ks]
        counts = np.bincount(ps, minlength=grid.size).tolist()
        cl = cs.tolist()
        seen: list[tuple[int, ...]] = []
        k = 0
        for n in counts:
            seen.append(tuple(cl[k : k + n]))
            k += n
        order = np.argsort(cs, kind="stable")
        by_counts = np.bincount(cs, minlength=grid.size).tolist()
        pl = ps[order].tolist()
        by: list[tuple[int, ...]] = []
        k = 0
        for n in by_counts:
            by.append(tuple(pl[k : k + n]))
            k += n
        self.seen: tuple[tuple[int, ...], ...] = tuple(seen)
        self.seen_sets: tuple[frozenset[int], ...] = tuple(frozenset(s) for s in seen)
        self.seen_by: tuple[tuple[int, ...], ...] = tuple(by)

    def observes(self, p: int, c: int) -> bool:
        return c in self.seen_sets[p]


_CACHE: dict[tuple[int, int], Visibility] = {}


def visibility(grid: Grid, rho: int = 2) -> Visibility:
    """The cached `Visibility` of ``grid`` at radius ``rho``."""
    key = (id(grid), rho)
    v = _CACHE.get(key)
    if v is None or v.grid is not grid:
        v = Visibility(grid, rho)
        _CACHE[key] = v
    return v
