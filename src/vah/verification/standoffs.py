"""Stand-off candidates C_t (paper, Verification-First baselines and Eq. vah_assignment; SPEC.md).

For a set U of unresolved claimed cells: candidate stand-offs are free cells not
in X_t and not occupied by a parked robot from which at least one cell of U is
visible; (robot, stand-off) is feasible when the stand-off is reachable from the
robot with X_t and parked robots as walls, and d_i(u) is the BFS (geometric A*)
distance in that map. The baselines, VAH's deterministic module and the LLM
prompt all use this one computation.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from itertools import compress
from types import MappingProxyType
from typing import Any

import numpy as np

from vah import native
from vah.sensing import Visibility
from vah.world import INF, Grid

# by_column's loop in C (`_dump.c`); None runs the Python loop
_native: Any = native.load("vah.verification._dump")


class _Row(Mapping[int, int]):
    """u -> d_i(u) over the feasible stand-offs of one robot, read from its row of the
    distance matrix (``INF``: infeasible) in stand-off order, the order of a dict built
    from it. Built only when asked: a close event with hundreds of idle robots asks
    most rows only whether the robot's own cell is a stand-off."""

    __slots__ = ("_col", "_row", "_us")

    def __init__(self, us: list[int], col: dict[int, int], row: list[int]) -> None:
        self._us, self._col, self._row = us, col, row

    def __getitem__(self, u: int) -> int:
        d = self._row[self._col[u]]
        if d >= INF:
            raise KeyError(u)
        return d

    def __contains__(self, u: object) -> bool:
        j = self._col.get(u)  # type: ignore[call-overload]
        return j is not None and self._row[j] < INF

    def __iter__(self) -> Iterator[int]:
        return (u for u, d in zip(self._us, self._row, strict=True) if d < INF)

    def __len__(self) -> int:
        return sum(1 for d in self._row if d < INF)

    def __bool__(self) -> bool:  # (a scan of the row in C, not a count in Python)
        return bool(self._row) and min(self._row) < INF

    def items(self):  # one pass, not a lookup per key
        return [(u, d) for u, d in zip(self._us, self._row, strict=True) if d < INF]


_NONE: Mapping[int, int] = MappingProxyType({})  # a robot that reaches no stand-off


class _Rows(Mapping[int, Mapping[int, int]]):
    """robot -> its `_Row` (``Standoffs.dist`` as `standoffs` builds it), each row read
    out of the matrix when first asked; an empty mapping for a robot that reaches no
    stand-off (most of a close event's idle robots)."""

    __slots__ = ("_col", "_mat", "_of", "_reach", "_rows", "_us")

    def __init__(self, robots: list[int], us: list[int], mat: Any) -> None:
        self._of = {i: k for k, i in enumerate(robots)}
        self._us, self._mat = us, mat
        self._reach = (mat < INF).any(axis=1).tolist() if len(us) else [False] * len(robots)
        self._rows: dict[int, list[int]] = {}
        self._col = {u: j for j, u in enumerate(us)}

    def __getitem__(self, i: int) -> Mapping[int, int]:
        k = self._of[i]
        if not self._reach[k]:
            return _NONE
        row = self._rows.get(k)
        if row is None:
            row = self._rows[k] = self._mat[k].tolist()
        return _Row(self._us, self._col, row)

    def __iter__(self) -> Iterator[int]:
        return iter(self._of)

    def __len__(self) -> int:
        return len(self._of)


@dataclass(frozen=True)
class Standoffs:
    """``visible[u]``: cells of U seen from u; ``dist[i][u]``: d_i(u) for feasible pairs."""

    visible: dict[int, frozenset[int]]
    dist: Mapping[int, Mapping[int, int]]
    # the robots in order, the stand-offs in ``visible`` order and d_i(u) as an array
    # of a row per stand-off, a column per robot (INF: infeasible): what `by_standoff`
    # reads without inverting ``dist``
    _columns: tuple[tuple[int, ...], list[int], Any] | None = None

    def feasible(self, robot: int) -> Mapping[int, int]:
        return self.dist.get(robot, {})

    def cells(self) -> list[int]:
        return sorted(self.visible)

    def matrix(self, robots: list[int], us: list[int]) -> Any:
        """d_i(u) with a row per robot of ``robots`` and a column per stand-off of ``us``
        (INF: infeasible), an int64 array: a record prices every (robot, stand-off) pair
        of the initial call at once (`vah.methods.vah.build_record`)."""
        cols = self._columns
        if cols is not None and cols[0] == tuple(robots):
            at = {u: j for j, u in enumerate(cols[1])}
            return np.ascontiguousarray(cols[2][[at[u] for u in us]].T, dtype=np.int64)
        rows = [[self.feasible(i).get(u, INF) for u in us] for i in robots]
        return np.array(rows, dtype=np.int64).reshape(len(robots), len(us))

    def by_standoff(self, robots: list[int]) -> dict[int, dict[int, int]]:
        """u -> {i: d_i(u)} over the feasible pairs of ``robots``, in their order (the
        stand-offs no robot reaches are absent)."""
        cols = self._columns
        inv: dict[int, dict[int, int]] = {}
        if cols is not None and cols[0] == tuple(robots):
            rs, us, m = cols
            return by_column(rs, us, m, m < INF)  # distances are exact or INF
        for i in robots:
            for u, d in self.dist.get(i, {}).items():
                inv.setdefault(u, {})[i] = d
        return inv


def by_column(
    robots: Sequence[int], us: list[int], values: Any, ok: Any
) -> dict[int, dict[int, int]]:
    """u -> {i: value} from arrays with a row per stand-off of ``us`` and a column per
    robot of ``robots``, over the pairs ``ok`` marks, robots in order; stand-offs with
    no such pair are absent. One ``zip`` per stand-off (``compress`` where some pair is
    left out), not one insertion call per pair: records of large fleets hold millions."""
    if _native is not None:  # the same loop in C (`_dump.c`); None for other arrays
        got = _native.by_column(robots, us, values, ok)
        if got is not None:
            return got
    inv: dict[int, dict[int, int]] = {}
    every = ok.all(axis=1).tolist()
    for u, col, all_ok, keep in zip(us, values.tolist(), every, ok.tolist(), strict=True):
        row = (
            dict(zip(robots, col, strict=True))
            if all_ok
            else dict(compress(zip(robots, col, strict=True), keep))
        )
        if row:
            inv[u] = row
    return inv


def standoffs(
    grid: Grid,
    vis: Visibility,
    U: Iterable[int],
    Xt: frozenset[int],
    pos: list[int],
    parked: Iterable[int],
    robots: Iterable[int],
    need: frozenset[int] | None = None,
    held: frozenset[int] = frozenset(),
) -> Standoffs:
    """C_t for ``U`` and the given ``robots`` (those that may be dispatched). ``need``:
    only the stand-offs that see a cell of it (each still lists every cell of U it sees);
    the close event's record offers no stand-off that sees only watched cells. ``held``:
    more walls for d_i(u) (close and retry records: the other verifiers' stand-offs,
    each held for good once its verifier is there)."""
    U = frozenset(U)
    parked_cells = frozenset(pos[j] for j in parked)
    visible = _visible(grid, vis, U, Xt, parked_cells)
    if need is not None:
        visible = {u: v for u, v in visible.items() if not v.isdisjoint(need)}
    walls_all = Xt | parked_cells | held
    robots = list(robots)
    us = list(visible)
    ps = [pos[i] for i in robots]
    # d_i(u) with X_t and the other parked robots as walls (a robot's own cell is not a
    # wall for it): one compiled BFS per robot, or per stand-off when those are fewer
    # (a close event with many idle robots); same distances either way
    if len(us) >= len(robots):
        mat = grid.distance_rows(ps, us, walls_all, walls_at="roots")
    else:
        mat = grid.distance_rows(us, ps, walls_all, walls_at="cols").T
    columns = (tuple(robots), us, mat.T)
    return Standoffs(visible, _Rows(robots, us, mat), columns)


_VISIBLE: list[tuple[Grid, Visibility, tuple, dict[int, frozenset[int]]]] = []


def _visible(
    grid: Grid, vis: Visibility, U: frozenset[int], Xt: frozenset[int], parked: frozenset[int]
) -> dict[int, frozenset[int]]:
    """Candidate stand-offs u (free, not in X_t, not parked on) -> the cells of U seen
    from u, in cell order. The last few answers are kept: V is called many times between
    two changes of X_t or of the parked robots (one E1 call per finished verifier)."""
    key = (U, Xt, parked)
    for g, vs, k, v in _VISIBLE:  # the objects themselves, not ids (ids are reused)
        if g is grid and vs is vis and k == key:
            return v
    cand: set[int] = set()
    for c in U:
        cand.update(vis.seen_by[c])
    visible: dict[int, frozenset[int]] = {}
    for u in sorted(cand):
        if u in Xt or u in parked or grid.blocked[u]:
            continue
        visible[u] = vis.seen_sets[u] & U
    _VISIBLE.insert(0, (grid, vis, key, visible))
    del _VISIBLE[4:]
    return visible


def greedy_cover(
    so: Standoffs, U: Iterable[int], robots: list[int]
) -> list[tuple[int, int, frozenset[int]]]:
    """Greedy set cover, Eq. (baseline_greedy_cover) and (baseline_cover_update).

    Each step picks the feasible (robot, stand-off) pair covering most of U, ties by
    shorter distance, then lower robot index (then lower stand-off id); one stand-off
    per robot, distinct stand-offs. Returns (robot, stand-off, newly covered cells).
    """
    left = set(U)
    free_robots = sorted(robots)
    used: set[int] = set()
    out: list[tuple[int, int, frozenset[int]]] = []
    while left and free_robots:
        best = None
        for i in free_robots:
            for u, d in so.feasible(i).items():
                if u in used:
                    continue
                gain = len(so.visible[u] & left)
                if gain == 0:
                    continue
                key = (-gain, d, i, u)
                if best is None or key < best:
                    best = key
        if best is None:
            break
        _, _, i, u = best
        covered = frozenset(so.visible[u] & left)
        out.append((i, u, covered))
        left -= covered
        used.add(u)
        free_robots.remove(i)
    return out
