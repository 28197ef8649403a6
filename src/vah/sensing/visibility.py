"""Which cells a robot observes from a cell (paper, Problem Formulation / Environment).

A robot at p observes c when ||c - p||_inf <= rho and every cell strictly between
p and c on the Bresenham line from p to c is free in the ground truth (SPEC.md /
Sensing). Claimed cells and robots never block sight. The tables are built once per
(grid, rho) and cached: scans run every step for every robot.
"""

from __future__ import annotations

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
        w, h, bl = grid.width, grid.height, grid.blocked
        seen: list[tuple[int, ...]] = []
        by: list[list[int]] = [[] for _ in range(grid.size)]
        for p in range(grid.size):
            if bl[p]:
                seen.append(())
                continue
            px, py = p % w, p // w
            out = []
            for cy in range(max(0, py - rho), min(h, py + rho + 1)):
                for cx in range(max(0, px - rho), min(w, px + rho + 1)):
                    c = cy * w + cx
                    if bl[c]:
                        continue
                    line = bresenham((px, py), (cx, cy))
                    if all(not bl[y * w + x] for x, y in line[1:-1]):
                        out.append(c)
                        by[c].append(p)
            seen.append(tuple(out))
        self.seen: tuple[tuple[int, ...], ...] = tuple(seen)
        self.seen_sets: tuple[frozenset[int], ...] = tuple(frozenset(s) for s in seen)
        self.seen_by: tuple[tuple[int, ...], ...] = tuple(tuple(b) for b in by)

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
