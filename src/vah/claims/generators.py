"""The four claim categories (paper, Experiments / Claim Categories; SPEC.md / Operator and claims).

Each generator is a pure function of the fleet state at t_H, the trusted
trajectories and a seeded generator. Claimed cells are free, never a robot's
current cell, never a pickup; drop-offs only in Kill. `draw_claim` redraws
inadmissible draws (Low, High, Mixed: every remaining job must stay feasible in
F \\ X; Kill: every chosen drop-off must be sealed) and counts every redraw by cause.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vah.errors import ClaimError
from vah.planning import Trajectory
from vah.registry import Registry
from vah.world import INF, Grid, Job, morph


@dataclass(frozen=True)
class ClaimState:
    """What a generator may look at: the state at t_H and the trusted trajectories."""

    grid: Grid
    rho: int
    t_H: int
    pos: tuple[int, ...]
    carrying: tuple[bool, ...]
    delivered: tuple[bool, ...]
    jobs: tuple[Job, ...]
    trusted: tuple[Trajectory, ...]
    pickups: frozenset[int]
    dropoffs: frozenset[int]
    # cells already claimed (a later claim of repeated claims): never claimed
    # again, and walls when the new claim is checked for feasibility (Naive keeps them all)
    taken: frozenset[int] = frozenset()
    # derived arrays shared by the draws of one state (eligible runs of `_stick`)
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.jobs)

    def remaining(self, i: int) -> list[int]:
        """Cells of robot i's remaining trusted trajectory after its current cell, in order."""
        if self.delivered[i]:
            return []
        return list(self.trusted[i].cells[1:])

    def trajectory_cells(self) -> set[int]:
        out: set[int] = set()
        for i in range(self.n):
            if not self.delivered[i]:
                out.update(self.trusted[i].cells)
        return out


class Redraw(Exception):
    """This draw is inadmissible; the message is the counted cause."""


@dataclass
class ClaimDraw:
    cells: frozenset[int]
    redraws: dict[str, int] = field(default_factory=dict)
    draws: int = 1
    detail: dict = field(default_factory=dict)


def _eligible(st: ClaimState, kill: bool = False) -> Callable[[int], bool]:
    key = ("eligible_fn", kill)  # one test per state (its robots' cells made into a set once)
    hit = st._memo.get(key)
    if hit is not None:
        return hit
    bl = st.grid.blocked
    occupied = set(st.pos)

    taken = st.taken

    def ok(c: int) -> bool:
        if bl[c] or c in occupied or c in st.pickups or c in taken:
            return False
        return kill or c not in st.dropoffs

    st._memo[key] = ok
    return ok


def _robots_with_path(st: ClaimState) -> list[int]:
    hit = st._memo.get("with_path")  # the same for every draw of a state
    if hit is None:
        ok = _eligible(st)
        hit = st._memo["with_path"] = [
            i for i in range(st.n) if any(ok(c) for c in st.remaining(i))
        ]
    return list(hit)


def _single(st: ClaimState, i: int, rng: np.random.Generator, taken: set[int]) -> int:
    memo = st._memo.setdefault("single", {})  # robot -> its eligible cells, ascending
    pool = memo.get(i)
    if pool is None:
        ok = _eligible(st)
        pool = memo[i] = sorted({c for c in st.remaining(i) if ok(c)})
    cells = [c for c in pool if c not in taken]
    if not cells:
        raise Redraw("robot has no eligible cell on its remaining trajectory")
    return cells[int(rng.integers(len(cells)))]


def _runs(st: ClaimState, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Where a straight run of ``length`` eligible cells starts: (rows, cols) boolean
    arrays of the horizontal runs (h x (w - length + 1)) and the vertical ones
    ((h - length + 1) x w), computed once per state and length."""
    key = ("runs", length)
    hit = st._memo.get(key)
    if hit is not None:
        return hit
    g = st.grid
    e = st._memo.get("eligible")
    if e is None:
        e = np.frombuffer(g.blocked, dtype=np.uint8) == 0
        bad = set(st.pos) | st.pickups | st.taken | st.dropoffs
        if bad:
            e[np.fromiter(bad, dtype=np.int64, count=len(bad))] = False
        e = e.reshape(g.height, g.width)
        st._memo["eligible"] = e
    w, h = g.width, g.height
    hor = np.ones((h, max(0, w - length + 1)), dtype=bool)
    ver = np.ones((max(0, h - length + 1), w), dtype=bool)
    for d in range(length):
        hor &= e[:, d : d + hor.shape[1]]
        ver &= e[d : d + ver.shape[0], :]
    st._memo[key] = (hor, ver)
    return hor, ver


def _stick(st: ClaimState, i: int, length: int, rng: np.random.Generator) -> list[int]:
    """A straight run of ``length`` eligible cells containing a cell of robot i's
    remaining trajectory, across the direction of travel where one fits.

    Vectorised over the trajectory (a Python scan per cell and offset was most of a
    large fleet's claim draw); the pool, its order and the draw are those of the scan:
    runs sorted as cell tuples, i.e. by first cell, a horizontal run before a vertical
    one from the same cell."""
    g = st.grid
    w = g.width
    memo = st._memo.setdefault("sticks", {})  # (robot, length) -> its pool (state only)
    pool = memo.get((i, length))
    if pool is None:
        pool = memo[(i, length)] = _stick_pool(st, i, length)
    if not len(pool):
        raise Redraw("no room for a stick on a remaining trajectory")
    k = int(pool[int(rng.integers(len(pool)))])
    s0, step = k >> 1, (1 if k & 1 == 0 else w)
    return [s0 + d * step for d in range(length)]


def _stick_pool(st: ClaimState, i: int, length: int) -> np.ndarray:
    """`_stick`'s pool: the runs as sorted keys (first cell * 2, + 1 for a vertical run)."""
    g = st.grid
    w, h = g.width, g.height
    path = np.asarray(st.trusted[i].cells, dtype=np.int64)
    c, prev = path[1:], path[:-1]
    moved = c != prev
    c, prev = c[moved], prev[moved]
    travel_h = np.abs(c - prev) == 1
    x, y = c % w, c // w
    hor, ver = _runs(st, length)
    across: list[np.ndarray] = []
    along: list[np.ndarray] = []
    off = np.arange(length, dtype=np.int64)[:, None]  # every offset at once: (length, cells)
    for horizontal in (True, False):
        if horizontal:
            x0 = x[None, :] - off
            v = (x0 >= 0) & (x0 + length <= w)
            start = y[None, :] * w + x0
            v[v] = hor.ravel()[(y[None, :] * hor.shape[1] + x0)[v]]
        else:
            y0 = y[None, :] - off
            v = (y0 >= 0) & (y0 + length <= h)
            start = y0 * w + x[None, :]
            v[v] = ver.ravel()[start[v]]  # (ver has the grid's width)
        # sorts as the cell tuples do (a run of one cell is the same either way)
        key = start * 2 + (0 if horizontal or length == 1 else 1)
        is_across = (travel_h != horizontal)[None, :]
        across.append(key[v & is_across])
        along.append(key[v & ~is_across])
    pool = np.unique(np.concatenate(across)) if across else np.empty(0, dtype=np.int64)
    if not len(pool):
        pool = np.unique(np.concatenate(along)) if along else pool
    return pool


def low(st: ClaimState, rng: np.random.Generator) -> tuple[set[int], dict]:
    """k ~ U{1..N} robots without replacement, one claimed cell on each one's trajectory."""
    k = int(rng.integers(1, st.n + 1))
    robots = _robots_with_path(st)
    if len(robots) < k:
        raise Redraw("fewer robots with a remaining trajectory than k")
    chosen = sorted(int(r) for r in rng.choice(robots, size=k, replace=False))
    out: set[int] = set()
    for i in chosen:
        out.add(_single(st, i, rng, out))
    return out, {"k": k, "robots": chosen}


def high(st: ClaimState, rng: np.random.Generator) -> tuple[set[int], dict]:
    """On every robot's remaining trajectory one stick of length l ~ U{2..5}."""
    out: set[int] = set()
    lengths = {}
    robots = [i for i in range(st.n) if st.remaining(i)]
    if not robots:
        raise Redraw("no robot has a remaining trajectory")
    for i in robots:
        ell = int(rng.integers(2, 6))
        lengths[i] = ell
        out.update(_stick(st, i, ell, rng))
    return out, {"lengths": lengths}


def _near_far(st: ClaimState) -> tuple[list[int], list[int]]:
    """The mixed category's candidate pools of a state, ascending (a draw drops the cells it
    has claimed already): eligible cells off every trajectory with a neighbour on one, and
    eligible wall-adjacent cells farther than rho + 1 (Manhattan) from every trajectory.
    Made once per state: a large fleet's state is redrawn from many times."""
    hit = st._memo.get("near_far")
    if hit is not None:
        return hit
    g, ok = st.grid, _eligible(st)
    on_path = st.trajectory_cells()
    near = [
        x
        for x in range(g.size)
        if ok(x) and x not in on_path and any(nb in on_path for nb in g.neighbours[x])
    ]
    w = g.width
    lim = st.rho + 1
    # Manhattan distance of every cell to the nearest trajectory cell, in one pass
    grid_ = np.ones((g.height, w), dtype=np.int8)
    if on_path:
        idx = np.fromiter(on_path, dtype=np.int64, count=len(on_path))
        grid_.ravel()[idx] = 0
        manhattan = morph.manhattan(grid_ == 0).ravel()
    else:
        manhattan = np.full(g.size, lim + 1, dtype=np.int64)

    def far_ok(x: int) -> bool:
        if not ok(x):
            return False
        cx, cy = x % w, x // w
        if len(g.neighbours[x]) == 4 and 0 < cx < w - 1 and 0 < cy < g.height - 1:
            return False  # not 4-adjacent to a wall or shelf
        return bool(manhattan[x] > lim)

    far = [x for x in range(g.size) if far_ok(x)]
    hit = st._memo["near_far"] = (near, far)
    return hit


def mixed_pairs(n: int) -> list[tuple[int, int]]:
    """Admissible (k_s, k_m): 0 <= k_s, k_m <= ceil(N/2) and 1 <= k_s + k_m <= N."""
    c = math.ceil(n / 2)
    return [(a, b) for a in range(c + 1) for b in range(c + 1) if 1 <= a + b <= n]


def _mixed_pair_count(n: int) -> int:
    """``len(mixed_pairs(n))``: the (c + 1)^2 pairs but (0, 0), and (c, c) when 2c > n."""
    c = math.ceil(n / 2)
    return (c + 1) ** 2 - 1 - (1 if 2 * c > n else 0)


def _mixed_pair(n: int, k: int) -> tuple[int, int]:
    """``mixed_pairs(n)[k]`` without the list (a quarter of a million pairs at N = 1000):
    the pairs are the grid in row order after (0, 0); the one other excluded pair, (c, c),
    is the grid's last."""
    if not 0 <= k < _mixed_pair_count(n):
        raise IndexError(k)
    a, b = divmod(k + 1, math.ceil(n / 2) + 1)
    return a, b


def mixed(st: ClaimState, rng: np.random.Generator) -> tuple[set[int], dict]:
    """k_s single cells and k_m sticks on trajectories, m_n near-path and m_f far cells."""
    ks, km = _mixed_pair(st.n, int(rng.integers(_mixed_pair_count(st.n))))
    c = math.ceil(st.n / 2)
    mn = int(rng.integers(1, c + 1))
    mf = int(rng.integers(0, c + 1))
    robots = _robots_with_path(st)
    if len(robots) < ks + km:
        raise Redraw("fewer robots with a remaining trajectory than k_s + k_m")
    chosen = [int(r) for r in rng.choice(robots, size=ks + km, replace=False)]
    out: set[int] = set()
    for i in chosen[:ks]:
        out.add(_single(st, i, rng, out))
    for i in chosen[ks:]:
        out.update(_stick(st, i, int(rng.integers(2, 6)), rng))
    near_all, far_all = _near_far(st)
    near = [x for x in near_all if x not in out]
    if len(near) < mn:
        raise Redraw("too few near-path cells")
    out.update(int(x) for x in rng.choice(near, size=mn, replace=False))
    far = [x for x in far_all if x not in out]
    if len(far) < mf:
        raise Redraw("too few far wall-adjacent cells")
    if mf:
        out.update(int(x) for x in rng.choice(far, size=mf, replace=False))
    return out, {"k_s": ks, "k_m": km, "m_n": mn, "m_f": mf, "robots": sorted(chosen)}


def kill(st: ClaimState, rng: np.random.Generator) -> tuple[set[int], dict]:
    """k ~ U{1..N} robots with undelivered jobs; claim every free 4-neighbour of each
    one's drop-off, so that it is unreachable in F \\ X."""
    k = int(rng.integers(1, st.n + 1))
    pending = [i for i in range(st.n) if not st.delivered[i]]
    if len(pending) < k:
        raise Redraw("fewer robots with undelivered jobs than k")
    chosen = sorted(int(r) for r in rng.choice(pending, size=k, replace=False))
    ok = _eligible(st, kill=True)
    out: set[int] = set()
    for i in chosen:
        for nb in st.grid.neighbours[st.jobs[i].dropoff]:
            if not ok(nb):
                raise Redraw("a drop-off neighbour cannot be claimed (robot or pickup there)")
            out.add(nb)
    return out, {"k": k, "robots": chosen}


def feasible_jobs(st: ClaimState, claim: set[int]) -> list[int]:
    """Robots whose remaining job is unreachable in F \\ X (parked robots and ``st.taken`` as
    walls)."""
    parked = frozenset(st.pos[i] for i in range(st.n) if st.delivered[i])
    walls = frozenset(claim) | parked | st.taken
    bad = []
    g = st.grid
    # the grid is undirected: one component labelling of F \ walls answers every robot
    # whose legs' ends are off the walls (a BFS per robot and leg was most of a large
    # fleet's claim draw); the rest ask the BFS as before, so the answers are the same
    free = np.frombuffer(g.blocked, dtype=np.uint8) == 0
    if walls:
        free = free.copy()
        free[np.fromiter(walls, dtype=np.int64, count=len(walls))] = False
    lab = morph.label(free.reshape(g.height, g.width))[0].ravel().tolist()
    for i in range(st.n):
        if st.delivered[i]:
            continue
        j = st.jobs[i]
        legs = [j.dropoff] if st.carrying[i] else [j.pickup, j.dropoff]
        at = st.pos[i]
        # a robot may stand on a cell claimed earlier (Nominal ignores claims): not a wall for it
        mine = walls - {at} if at in st.taken else walls
        for goal in legs:
            if mine is walls and lab[at] and lab[goal]:
                if lab[at] != lab[goal]:
                    bad.append(i)
                    break
            elif g.distances(goal, mine)[at] >= INF:
                bad.append(i)
                break
            at = goal
    return bad


CATEGORIES = Registry("claim category")
CATEGORIES.register("low", "one isolated cell on the trajectories of k ~ U{1..N} robots", low)
CATEGORIES.register("high", "a straight stick of length 2..5 across every robot's trajectory", high)
CATEGORIES.register(
    "mixed", "on-path cells and sticks plus near-path and far wall-adjacent cells", mixed
)
CATEGORIES.register("kill", "seals the drop-offs of k ~ U{1..N} robots", kill)


def draw_claim(
    category: str, st: ClaimState, rng: np.random.Generator, budget: int = 500
) -> ClaimDraw:
    """Draw an admissible claim of ``category``, redrawing (and counting) as needed."""
    gen = CATEGORIES.spec(category).factory
    causes: Counter[str] = Counter()
    for attempt in range(1, budget + 1):
        try:
            cells, detail = gen(st, rng)
            if not cells:
                raise Redraw("empty claim")
            if category == "kill":
                chosen = detail["robots"]
                sealed = set(feasible_jobs(st, cells))
                if not set(chosen) <= sealed:
                    raise Redraw("a chosen drop-off stays reachable")
            elif feasible_jobs(st, cells):
                raise Redraw("Naive Replan would be infeasible")
        except Redraw as why:
            causes[str(why)] += 1
            continue
        return ClaimDraw(frozenset(cells), dict(sorted(causes.items())), attempt, detail)
    raise ClaimError(
        f"no admissible {category} claim in {budget} draws at t_H={st.t_H} (causes: {dict(causes)})"
    )
