"""VAH, Verify-Adapt-Hold (paper, Methodology): the verification module V assigns
Verify / Adapt / Hold (Rest at close) and four events drive role updates.

- initial call at t_H: V for every robot (Eq. vah_assignment).
- E0 incidental scan: X_t shrank but no verifier's watch completed: replan, no call.
- E1 watch resolved: W_i within X_t is empty: V for that verifier, who Adapts.
- E2 drop-off: a robot delivered while jobs remain: idle, no call.
- E3 close: X_t non-empty and (no jobs remain, or some job is unreachable with X_t
  as walls): V for the idle robots (the enclosed robots if none is idle).

Every answer is validated (`vah.verification.validate`) before it is executed;
an invalid one is replaced by the deterministic module's answer and counted.
Execution (Methodology / Execution with the Shared Planner), through the fleet's
planning service `Fleet.plan`: Hold trajectories, and those of verifiers on their
way to an on-path stand-off, are kept and reserved first; then Verify and Adapt
robots are planned on F \\ X_t; after an assignment change only the affected robots
are replanned; after a scan that changes X_t every remaining Verify / Adapt
trajectory is replanned (kept when safe and no replan has fewer moves). A verifier
that cannot be planned goes back to V ("retry") a bounded number of times.

Lazy execution (docs/semantics.md): an Adapt robot's detour is provisional, so it is
planned on F minus X_t but follows its trusted trajectory for as long as a detour can
still start; with rho = 2 the robot usually sees the claimed cell itself first, and a
false cell then costs it nothing. A verifier whose trusted trajectory reaches its
stand-off past such cells keeps it the same way. V is told both (``sees_first``,
``detour_by``, ``on_path``) and prices them.
"""

from __future__ import annotations

import hashlib
from array import array
from collections import Counter
from collections.abc import Sequence
from itertools import islice
from typing import Any

import numpy as np

from vah import native
from vah.errors import VerificationError
from vah.methods.base import IDLE, JOB, STANDOFF, TRUTH, UNRESOLVED, Fleet, wall_free_legs
from vah.methods.registry import METHODS
from vah.planning import Trajectory
from vah.verification import (
    VERIFIERS,
    Assignment,
    ClusterInfo,
    DeterministicVerifier,
    RobotInfo,
    ScanInfo,
    StandoffInfo,
    Standoffs,
    VAnswer,
    VerificationModule,
    VInput,
    standoffs,
    validate,
)
from vah.verification.record import json_parts_spliced
from vah.verification.roles import ROLE, Role
from vah.verification.standoffs import by_column
from vah.world import INF

# build_record's reuse loops compiled (`_reuse_rows`); None: the Python loops
_dump: Any = native.load("vah.verification._dump")

MAX_RETRIES = 3
ASIDE_TRIES = 64  # cells `VAH.rest` checks for walling nobody in, nearest first
# adapt_slack without a bound: an Adapt robot keeps gamma_i while any detour can still start
LAZY = 10**6


def _K(fleet: Fleet, i: int) -> int | None:
    """K_i = min{k >= 0 : p_i(t + k) in X_t} on the robot's current trajectory."""
    xt = fleet.Xt
    for k, c in enumerate(fleet.robots[i].plan.suffix(fleet.t).cells):
        if c in xt:
            return k
    return None


class Routes:
    """The distances one record of V needs, with its walls built once: X_t and parked
    robots (``walls``). Every BFS is rooted at a robot, a job cell or a stand-off and
    cached by the grid, so all (robot, stand-off) pairs of a call share them."""

    def __init__(self, fleet: Fleet) -> None:
        self.fleet = fleet
        self.xt = fleet.unresolved()
        self.parked = fleet.parked_cells()
        # X_t | parked | observed real cells (walls too): the same object while the three
        # are (records come step after step with the same ones)
        m = fleet._record_memo.get("route_walls")
        real = fleet.known_real
        if m is not None and m[0] is self.xt and m[1] is self.parked and m[2] is real:
            self.walls = m[3]
        else:
            self.walls = self.xt | self.parked | real
            fleet._record_memo["route_walls"] = (self.xt, self.parked, real, self.walls)
        self._after: dict[tuple[int, int], array] = {}
        self._dist: dict[tuple[int, int], array] = {}
        self._moves: dict[int, int] = {}
        self._terms: dict[int, tuple] = {}

    def walls_of(self, i: int) -> frozenset[int]:
        p = self.fleet.robots[i].pos
        return self.walls - {p} if p in self.walls else self.walls

    def dist(self, root: int, i: int) -> array:
        """Distances to ``root`` with robot i's walls (X_t and the other parked robots)."""
        p = self.fleet.robots[i].pos
        key = (root, p if p in self.walls else -1)  # the walls depend on i only through that
        d = self._dist.get(key)
        if d is None:
            d = self._dist[key] = self.fleet.grid.distances(root, self.walls_of(i))
        return d

    def after(self, g: int, i: int) -> array:
        """Distances to job cell g once robot i has verified: the claim is expected to be
        resolved by then (every consequential cluster has a verifier on its way), so
        only parked robots are walls. Rooted at g: shared by every stand-off."""
        pk = self.parked
        p = self.fleet.robots[i].pos
        key = (g, p if p in pk else -1)
        d = self._after.get(key)
        if d is None:
            d = self._after[key] = self.fleet.grid.distances(g, pk - {p} if p in pk else pk)
        return d

    def terms(self, i: int, job: tuple[int, ...]) -> tuple:
        """The parts of `via_route` that do not depend on the stand-off, once per robot."""
        t = self._terms.get(i)
        if t is None:
            p = self.fleet.robots[i].pos
            first_leg = self.dist(job[0], i)
            tail = 0
            for a, b in zip(job, job[1:], strict=False):
                tail += self.dist(b, i)[a]
            t = self._terms[i] = (first_leg, tail, first_leg[p] + tail, self.trusted_moves(i))
        return t

    def prices(
        self, i: int, us: list[int], dus: list[int], pricing: str = "trusted"
    ) -> tuple[list[int], list[int], list[int]]:
        """`via_route`'s (arrival, detour, excess) for robot i and every stand-off of ``us``
        (``dus``: d_i(u)), the same numbers as one call per pair: `price_rows`' row."""
        if not us:
            return [], [], []
        dm = np.array([dus], dtype=np.int64)
        a, d, x = self.price_rows([i], us, dm, np.ones(dm.shape, dtype=bool), pricing)[:, 0]
        return a.tolist(), d.tolist(), x.tolist()

    def price_rows(
        self, robots: list[int], us: list[int], dm: np.ndarray, ok: np.ndarray, pricing: str
    ) -> np.ndarray:
        """`prices` of every robot of ``robots`` (rows) at every stand-off of ``us``
        (columns; ``dm``: d_i(u), ``ok``: the feasible pairs), as one (3, rows, columns)
        array of arrival, detour and excess: the same numbers at every feasible pair
        (elementwise the same sums; other pairs hold d_i(u)), with each robot's maps
        gathered into one row of a matrix instead of one pass of array calls per robot.
        ``robots`` is not empty."""
        nr, nu = dm.shape
        at = np.asarray(us, dtype=np.intp)
        zero = np.zeros(nu, dtype=np.int64)
        fl, af0, rest, af1 = ([zero] * nr for _ in range(4))
        scal = np.zeros((5, nr), dtype=np.int64)  # tail, base, trusted, free tail, arrive
        opt1 = np.zeros(nr, dtype=bool)  # the robot has option 1 (p -> u -> job)
        opt2 = np.zeros(nr, dtype=bool)  # and option 2 (p -> pickup -> u -> drop-off)

        def pick(d: array) -> np.ndarray:
            return np.frombuffer(d, dtype=np.int32)[at].astype(np.int64)

        for r, i in enumerate(robots):
            if not ok[r].any():
                continue  # (`prices` of no stand-off: nothing)
            job = self.fleet.job_waypoints(i)
            if not job:
                continue
            first_leg, tail, base, trusted = self.terms(i, job)
            if base >= INF:
                continue
            free_tail = sum(self.after(b, i)[a] for a, b in zip(job, job[1:], strict=False))
            fl[r] = pick(first_leg)
            af0[r] = pick(self.after(job[0], i))
            scal[:4, r] = tail, base, trusted, free_tail
            opt1[r] = True
            if len(job) == 2:
                scal[4, r] = first_leg[self.fleet.robots[i].pos]
                rest[r] = pick(self.dist(job[1], i))
                af1[r] = pick(self.after(job[1], i))
                opt2[r] = True
        tail_, base_, trusted_, free_, arrive_ = (v[:, None] for v in scal)
        FL = np.stack(fl)
        first = FL + tail_
        x1 = np.maximum(0, dm + np.stack(af0) + free_ - trusted_)
        arrive = arrive_ + FL
        R = np.stack(rest)
        x2 = np.maximum(0, arrive + np.stack(af1) - trusted_)
        opts = (
            (opt1[:, None] & (first < INF), x1, dm + first - base_, dm),
            (opt2[:, None] & (arrive < INF) & (R < INF), x2, arrive + R - base_, arrive),
        )
        a, d, x = dm, dm, dm  # no option: the trajectory ends on u
        have = np.zeros(dm.shape, dtype=bool)
        for okk, ox, od, oa in opts:
            if pricing == "legacy":
                better = (od < d) | ((od == d) & (oa < a))
            else:
                better = (ox < x) | ((ox == x) & ((oa < a) | ((oa == a) & (od < d))))
            take = okk & (~have | better)  # the first option wins ties, as min() does
            a, d, x = np.where(take, oa, a), np.where(take, od, d), np.where(take, ox, x)
            have |= okk
        return np.stack((a, d, x))

    def trusted_moves(self, i: int) -> int:
        m = self._moves.get(i)
        if m is None:  # once per robot and record, not per (robot, stand-off) pair
            m = self._moves[i] = self.fleet.moves_left(i)  # plan.suffix(t).moves()
        return m

    def adapt_cost(self, i: int) -> int | None:
        """Extra moves over gamma_i of the shortest route to i's job with X_t as walls."""
        f = self.fleet
        job = f.job_waypoints(i)
        if not job:
            return None
        at, total = f.robots[i].pos, 0
        for g in job:
            d = self.dist(g, i)[at]
            if d >= INF:
                return None
            total, at = total + d, g
        return max(0, total - self.trusted_moves(i))


def lazy_adapt(
    fleet: Fleet, routes: Routes, i: int, K: int | None, slack: int
) -> tuple[int | None, int | None]:
    """(sees_first, detour_by) of robot i: the first step of gamma_i whose scan sees
    gamma_i's first unresolved cell (step K), and the latest step before K at which a
    detour with X_t as walls still costs at most ``slack`` moves over the shortest one.
    When sees_first <= detour_by an Adapt robot that keeps gamma_i that long (lazy
    Adapt) sees the cell itself first and, if it is false, never detours."""
    if K is None or K == 0:
        return None, None
    cells = fleet.robots[i].plan.suffix(fleet.t).cells
    target = cells[K]
    seen = fleet.vis.seen_sets
    sees = next((k for k in range(K) if target in seen[cells[k]]), None)
    wp = list(fleet.job_waypoints(i))
    if not wp:
        return sees, None
    dist = [routes.dist(g, i) for g in wp]
    walls = routes.walls_of(i)

    # the route's length from cells[k] on leg ``leg``: dist[leg][c] plus the legs after
    # it, tail[leg] (INF when one is unreachable), summed once
    tail = [0] * len(wp)
    for j in range(len(wp) - 2, -1, -1):
        d = dist[j + 1][wp[j]]
        tail[j] = tail[j + 1] + d if d < INF and tail[j + 1] < INF else INF

    leg, moves, best, by = 0, 0, None, None
    last = len(wp) - 1
    for k in range(K):
        c = cells[k]
        if k and (c in walls):
            break
        if k and c != cells[k - 1]:
            moves += 1
        while leg < last and c == wp[leg]:
            leg += 1
        d = dist[leg][c]
        if d >= INF or tail[leg] >= INF:
            continue
        r = d + tail[leg]
        if best is None:
            best = moves + r
        if moves + r <= best + slack:
            by = k
    return sees, by


def via_route(
    fleet: Fleet,
    i: int,
    u: int,
    du: int | None = None,
    routes: Routes | None = None,
    pricing: str = "trusted",
) -> tuple[int, int, tuple[int, ...], int]:
    """How robot i visits stand-off u: straight there, or after its pickup (a verifier
    on its own way), then on to its job when that is reachable from u.

    Returns (arrival time at u, detour, waypoints, excess): ``detour`` is the extra
    mission travel against its shortest route with X_t as walls; ``excess`` prices the
    route against gamma_i, the moves left on its trajectory, with the claim expected
    resolved after the stand-off (``Routes.after``). ``pricing="trusted"``
    chooses the route of least excess, ``"legacy"`` the one of least detour."""
    r = routes or Routes(fleet)
    p = fleet.robots[i].pos
    if du is None:
        du = r.dist(p, i)[u]
    job = fleet.job_waypoints(i)
    if not job:
        return du, du, (u,), du
    first_leg, tail, base, trusted = r.terms(i, job)
    first = first_leg[u] + tail
    opts = []  # (excess, detour, arrival, waypoints)
    if first < INF and base < INF:
        free_tail = sum(r.after(b, i)[a] for a, b in zip(job, job[1:], strict=False))
        opts.append(
            (
                max(0, du + r.after(job[0], i)[u] + free_tail - trusted),
                du + first - base,
                du,
                (u, *job),
            )
        )
    if len(job) == 2:  # not carrying: p -> pickup -> u -> drop-off
        arrive = first_leg[p] + first_leg[u]
        rest = r.dist(job[1], i)[u]
        if arrive < INF and rest < INF and base < INF:
            opts.append(
                (
                    max(0, arrive + r.after(job[1], i)[u] - trusted),
                    arrive + rest - base,
                    arrive,
                    (job[0], u, job[1]),
                )
            )
    if not opts:  # the job is not reachable from u: the trajectory ends on u
        return du, du, (u,), du
    if pricing == "legacy":
        best = min(opts, key=lambda o: (o[1], o[2]))
    else:
        best = min(opts, key=lambda o: (o[0], o[2], o[1]))
    excess, detour, arrive, wps = best
    return arrive, detour, wps, excess


def on_path_standoffs(fleet: Fleet, i: int, candidates, lazy: bool = False) -> dict[int, int]:
    """Stand-offs gamma_i reaches before its first unresolved cell: u -> steps k. With
    ``lazy`` also those past unresolved cells, each seen by the robot's own scan from
    an earlier cell of gamma_i (with rho >= 1 always: the cell before it is adjacent),
    as long as u is reached before any real obstacle it knows of."""
    out: dict[int, int] = {}
    if not candidates:  # (most robots of a close record: parked, no stand-off to reach)
        return out
    xt = fleet.Xt
    real = fleet.known_real
    seen = fleet.vis.seen_sets
    cells = fleet.robots[i].plan.suffix(fleet.t).cells
    for k, c in enumerate(cells):
        if c in real:
            break
        if c in xt and not (
            lazy and k > 0 and any(c in seen[cells[j]] for j in range(max(0, k - 3), k))
        ):
            break
        if c in candidates and c not in out:
            out[c] = k
    return out


HUB_LEGS = 8  # `VAH._concerned`: legs ending on one cell that share a BFS map of it
CELL_SETS = 8192  # plans whose cells `_meets` keeps as sets (all dropped past this)


def _meets(
    plan: Trajectory,
    t: int,
    cells: frozenset[int],
    sets: dict[int, tuple[tuple[int, ...], frozenset[int]]],
) -> bool:
    """Does ``plan.suffix(t)`` pass a cell of ``cells`` (a few cells)? A scan asks it of
    every mover, and a plan is asked again at many scans (with 1000 robots 243625 asks
    of 5427 plans, 343 cells long): ``sets`` keeps each plan's cells as a set (by the
    identity of its cells), so most asks are a few set lookups, not a scan."""
    seq = plan.cells
    e = sets.get(id(seq))
    if e is None:  # (an entry holds its tuple: its id is not reused while kept)
        if len(sets) >= CELL_SETS:
            sets.clear()
        e = sets[id(seq)] = (seq, frozenset(seq))
    if e[1].isdisjoint(cells):
        return False
    k = min(max(t - plan.t0, 0), len(seq) - 1)
    for c in cells:
        if c in e[1]:
            try:
                seq.index(c, k)
            except ValueError:  # only before k
                continue
            return True
    return False


def _route_lengths(
    g, legs: tuple[int, ...], before: frozenset[int], maps: list[Sequence[int]], hubs: set[int]
) -> tuple[int, int]:
    """The shortest route through ``legs`` in order with ``before`` as walls, and with
    ``before`` minus the seen cells whose maps are ``maps`` (walled by the rest): per
    leg the shorter of the route avoiding every seen cell and the best one through a
    seen cell, exact. A leg ending on a cell in ``hubs`` reads one BFS map of it
    (shared by many robots); the others take a point-to-point search."""
    fb = fn = 0
    for a, b in zip(legs, legs[1:], strict=False):
        if b in hubs:
            d = g.distances(b, before)[a]
        elif a in hubs:
            d = g.distances(a, before)[b]
        else:
            d = g.distance(a, b, before)
        v = min(dc[a] + dc[b] for dc in maps)
        fb += d
        fn += v if v < d else d
    return fb, fn


def _via_bound(g, p: int, targets: tuple[int, ...], maps: list[Sequence[int]]) -> int:
    """A lower bound on the moves of any route from p through ``targets`` in order that
    passes one of the cells whose distance maps are ``maps`` (on some leg; the maps'
    walls must be a subset of the route's)."""
    legs = [p, *targets]
    static = wall_free_legs(g, p, targets)
    total = sum(static)
    best = INF
    for dc in maps:
        for k, s_k in enumerate(static):
            via = total - s_k + dc[legs[k]] + dc[legs[k + 1]]
            if via < best:
                best = via
    return best


def _close_need(xt: frozenset[int], watched: set[int]) -> frozenset[int] | None:
    """The cells a close assignment can still serve: X_t minus the cells ``watched`` by
    the active verifiers outside the record's update (None: nobody watches, every
    stand-off counts). A watched cell is resolved when its verifier arrives, so the
    deterministic module's close sends robots only to stand-offs that see an unwatched
    one; the record leaves the others out (each cost a BFS: most of a close record's
    stand-offs at the end of a large run)."""
    return xt - watched if watched else None


def needed_stations(fleet: Fleet) -> frozenset[int]:
    """The stations a job still needs: the drop-off of every undelivered robot, and its
    pickup while it has not picked up."""
    out = set()
    for r, j in zip(fleet.robots, fleet.jobs, strict=True):
        if not r.delivered:
            out.add(j.dropoff)
            if not r.carrying:
                out.add(j.pickup)
    return frozenset(out)


def _first_unresolved(fleet: Fleet, i: int) -> int | None:
    xt = fleet.Xt
    return next(
        (k for k, c in enumerate(fleet.robots[i].plan.suffix(fleet.t).cells) if c in xt), None
    )


def _xy_table(g) -> list[tuple[int, int]]:
    """Every cell id's (x, y), once per grid: a record holds every robot's trajectory."""
    key = (g.width, g.height)
    tab = _XY.get(key)
    if tab is None:
        tab = _XY[key] = [(c % g.width, c // g.width) for c in range(g.size)]
    return tab


_XY: dict[tuple[int, int], list[tuple[int, int]]] = {}


def _cell_json(g) -> tuple[list[bytes], list[int]]:
    """Every cell id's JSON ``[x,y]`` and its length plus one (the comma after it)."""
    key = (g.width, g.height)
    tab = _CJ.get(key)
    if tab is None:
        js = [b"[%d,%d]" % xy for xy in _xy_table(g)]
        tab = _CJ[key] = (js, [len(j) + 1 for j in js])
    return tab


_CJ: dict[tuple[int, int], tuple[list[bytes], list[int]]] = {}


def _plan_json(g, cells: tuple[int, ...]) -> list:
    """A plan's cells as a JSON list of [x, y], with an index k, where element k starts
    in it and the JSON from k (k = 0 first): the JSON of gamma_i from t is
    ``b"[" + js[start:]`` (`dump_json_spliced`). Records come a few steps apart, so
    `_json_from` moves the start on by those steps' cells instead of summing every cell
    again, and the records of one step share the bytes."""
    cj, _ = _cell_json(g)
    js = b"[" + b",".join(map(cj.__getitem__, cells)) + b"]"
    return [js, 0, 1, js]


def _json_from(g, cells: tuple[int, ...], pj: list, k: int) -> bytes:
    """The JSON of ``cells[k:]`` from the plan's `_plan_json` ``pj`` (updated in place;
    the last one made is kept: a step's records ask for the same k)."""
    k0 = pj[1]
    if k == k0:
        return pj[3]
    if k == 0:
        return pj[0]
    _, step = _cell_json(g)
    if k > k0:
        pj[2] += sum(map(step.__getitem__, islice(cells, k0, k)))
    else:
        pj[2] = 1 + sum(map(step.__getitem__, islice(cells, k)))
    pj[1] = k
    pj[3] = out = b"[" + pj[0][pj[2] :]
    return out


def _same_cells(a: Trajectory, b: Trajectory) -> bool:
    """Do two plans hold the same cells (an idle robot told to rest where it waits gets a
    new plan of its one cell)? Lengths first: most new plans differ in length."""
    return len(a.cells) == len(b.cells) and a.cells == b.cells


def _reuse_rows(
    robots: list,
    jobs: tuple,
    fast: dict[int, tuple],
    upd: set[int],
    blocked: dict[int, list[int]],
    xt: frozenset[int],
    epoch: int,
    t: int,
    digest: bool,
) -> tuple[list, list, list[int]]:
    """`build_record`'s reuse of the entries it made last (``fast``: robot -> what its
    entry was made of outside the update, the entry and its trajectory's JSON): with the
    same plan and X_t (or, for a plan that met none of X_t's cells, an X_t of the same
    epoch), the same k (a robot past its plan's end stays at its last cell: most of a
    large fleet late in a run) and the same state, the steps that made that entry and
    JSON give them again (several calls of one step, parked robots call after call).
    Returns each robot's entry and JSON (None where not reused; no JSON list without
    ``digest``) and the robots whose entry must be made, in order. `_dump.reuse_rows` is
    this loop compiled (tested against it)."""
    n = len(robots)
    infos: list = [None] * n
    pieces: list = [None] * n if digest else []
    slow: list[int] = []
    for i, (r, j) in enumerate(zip(robots, jobs, strict=True)):
        plan = r.plan
        f = fast.get(i)
        # (another X_t of the same epoch: a plan that met none of the old one's cells
        # meets none of the new one's, K stays None)
        # (a new plan of the same cells: a parked robot told again to rest where it is)
        if (
            f is not None
            and (f[0] is plan or _same_cells(f[0], plan))
            and (f[1] is xt or (f[13] == epoch and not f[14]))
        ):
            k = t - plan.t0
            if k <= 0:
                k = 0
            elif k >= len(plan.cells):
                k = len(plan.cells) - 1
            if (
                k == f[2]
                and r.pos == f[3]
                and r.role == f[4]
                and r.delivered == f[5]
                and r.carrying == f[6]
                and r.standoff == f[7]
                and r.watch == f[8]
                and j is f[9]
                and i not in upd
                and blocked.get(i) == f[10]
            ):
                infos[i] = f[11]
                if digest:
                    pieces[i] = f[12]
                if f[0] is not plan:
                    fast[i] = (plan, *f[1:])
                continue
        slow.append(i)
    return infos, pieces, slow


def build_record(
    fleet: Fleet,
    event: str,
    update: list[int],
    exclude: tuple[int, ...] = (),
    on_path: bool = True,
    pricing: str = "trusted",
    slack: int = 0,
    lazy_on_path: bool = False,
    narrow_close: bool = True,
) -> VInput:
    """The input record of V from the fleet (never the operator's message). Built from
    the fleet's own state, so its parts are constructed without re-validation (every
    field already has its declared type: cells are (x, y) tuples). ``narrow_close``:
    a close record offers only the stand-offs that see a cell no active verifier
    watches (`_close_need`); False offers every stand-off of X_t."""
    g = fleet.grid
    xyl = _xy_table(g)  # cell id -> (x, y)
    xy = xyl.__getitem__
    clusters = fleet.extra["clusters"]
    xt = fleet.unresolved()
    parked = fleet.parked()
    routes = Routes(fleet)
    unresolved_q = [q for q in clusters if q.cells & xt]
    pk = fleet.parked_cells()
    jobs = fleet.job_table()
    cut = fleet.unreachable(jobs.items(), xt, pk)
    # the clusters whose removal restores each cut robot's route: one labelling per
    # cluster for every robot (robot by robot, more clusters than the labelling cache
    # holds missed it every time: 15 of 17 CPU s with 40 robots under Kill)
    frees: dict[int, list[int]] = {i: [] for i in cut}
    if cut:
        for q in unresolved_q:
            w = xt - q.cells
            for i in cut:
                if fleet.reachable(i, jobs[i], w, pk):
                    frees[i].append(q.id)
    blocked = {i: frees[i] or [q.id for q in unresolved_q] for i in cut}
    upd = set(update)
    # the active verifiers outside the update: their stand-offs and watches
    ver = Role.VERIFY
    others = [r for j, r in enumerate(fleet.robots) if r.role == ver and j not in upd]
    busy = [r.standoff for r in others if r.standoff is not None]
    # real cells: walls. E1 may only answer Adapt (validate.py): no stand-off is offered.
    # A close or retry record's d_i(u) has the other verifiers' stand-offs as walls: one
    # of them can close the pocket a stand-off lies in for good (docs/semantics.md)
    so = (
        Standoffs({}, {})
        if event == "E1"
        else standoffs(
            g,
            fleet.vis,
            xt,
            xt | fleet.known_real,
            fleet.positions(),
            parked,
            update,
            _close_need(xt, set().union(*(r.watch for r in others if r.watch)))
            if event == "E3" and narrow_close
            else None,
            frozenset(busy) if event in ("E3", "retry") else frozenset(),
        )
    )
    consequential = frozenset().union(*(q.cells & xt for q in unresolved_q if q.impact == 1))
    onp: dict[int, dict[int, int]] = {}
    if on_path and event != "E1":
        for i in update:
            onp[i] = on_path_standoffs(fleet, i, so.feasible(i), lazy_on_path)
    else:
        onp = {i: {} for i in update}
    # E1 answers Adapt; close and retry go by reach: only the initial call prices
    priced = (
        _price_initial(so, routes, update, consequential, pricing) if event == "initial" else {}
    )
    # parts that repeat from call to call, built once: records are read, never changed
    memo = fleet._record_memo
    # robot -> (plan, its cells as (x, y), the indices of its cells in X_t, the X_t and
    # epoch of those): gamma_i from t is a slice of the first, K_i the first index from
    # t of the third. X_t only shrinks within an epoch, so the indices are filtered,
    # not found again
    traj_memo = memo.setdefault("trajectory", {})
    last_xt, epoch = memo.get("xt", (None, 0))
    if xt is not last_xt:
        if last_xt is None or not xt <= last_xt:
            epoch += 1
        memo["xt"] = (xt, epoch)
    t = fleet.t
    make = RobotInfo.of
    entries = memo.setdefault("robot_entries", {})  # robot -> (plan, key, RobotInfo)
    digest = not fleet.full_inputs  # the trace keeps the SHA-256 of the record's JSON
    # robot -> what its entry was last made of outside the update, the entry and its
    # trajectory's JSON (`_reuse_rows`); the others' entries are made below
    fast = memo.setdefault("robot_fast", {})
    reuse = _reuse_rows if _dump is None else _dump.reuse_rows
    robots, pieces, slow = reuse(
        fleet.robots, fleet.jobs, fast, upd, blocked, xt, epoch, t, digest
    )  # fmt: skip
    for i in slow:
        r, j = fleet.robots[i], fleet.jobs[i]
        plan = r.plan
        tm = traj_memo.get(i)
        if tm is not None and tm[0] is not plan and _same_cells(tm[0], plan):
            tm = traj_memo[i] = (plan, *tm[1:])  # a new plan of the same cells: kept
        if tm is None or tm[0] is not plan:
            cells = plan.cells
            hits = [] if xt.isdisjoint(cells) else [k for k, c in enumerate(cells) if c in xt]
            pj = _plan_json(g, cells) if digest else None
            tm = traj_memo[i] = (plan, [xyl[c] for c in cells], hits, xt, epoch, pj)
        elif tm[3] is not xt:
            if tm[4] == epoch:
                hits = [k for k in tm[2] if plan.cells[k] in xt] if tm[2] else tm[2]
            else:
                hits = [k for k, c in enumerate(plan.cells) if c in xt]
            tm = traj_memo[i] = (plan, tm[1], hits, xt, epoch, tm[5])
        k = t - plan.t0  # as Trajectory.suffix: the whole plan before t0, its last cell after
        n_cells = len(tm[1])
        if k <= 0:
            k = 0
        elif k >= n_cells:
            k = n_cells - 1
        if digest:
            pj = tm[5]
            if pj is None:  # memo made by a record of a small fleet
                pj = _plan_json(g, plan.cells)
                tm = traj_memo[i] = (*tm[:5], pj)
            pieces[i] = _json_from(g, plan.cells, pj, k)
        delivered = r.delivered
        K = None
        if tm[2] and not delivered:
            for h in tm[2]:
                if h >= k:
                    K = h - k
                    break
        if i in upd:  # adapt_cost first, then lazy_adapt: the order Routes caches in
            cost = routes.adapt_cost(i)
            sees, by = (None, None) if delivered else lazy_adapt(fleet, routes, i, K, slack)
        else:
            cost = sees = by = None
        own, w = r.standoff, r.watch
        bl = blocked.get(i)
        # every value the entry is made of: an equal key gives an equal entry, so the
        # last record's is reused (an E1 call's record differs from the one before it by
        # a robot or two; parked robots' entries stay the same for hundreds of steps)
        key = (
            k, r.pos, j.pickup, j.dropoff, r.carrying, delivered, r.role, own, w, K, bl,
            cost, sees, by,
        )  # fmt: skip
        got = entries.get(i)
        # (a new plan of the same cells: the entry reads the cells from k only, the key)
        if got is not None and got[1] == key and (got[0] is plan or _same_cells(got[0], plan)):
            if got[0] is not plan:
                entries[i] = (plan, key, got[2])
            info = got[2]
        else:
            info = make(
                {
                    "id": i,
                    "position": xyl[r.pos],
                    "pickup": xyl[j.pickup],
                    "dropoff": xyl[j.dropoff],
                    "carrying": r.carrying,
                    "delivered": delivered,
                    "role": r.role,
                    "standoff": xyl[own] if own is not None else None,
                    "watch": [xyl[c] for c in sorted(w)] if w else [],
                    "trajectory": tm[1][k:] if k else tm[1],
                    "K": K,
                    "blocked": bl is not None,
                    "blocked_by": bl if bl is not None else [],
                    "adapt_cost": cost,
                    "sees_first": sees,
                    "detour_by": by,
                }
            )
            entries[i] = (plan, key, info)
        robots[i] = info
        if i not in upd:  # (then cost, sees and by are None)
            piece = pieces[i] if digest else None
            fast[i] = (
                plan,
                xt,
                k,
                r.pos,
                r.role,
                delivered,
                r.carrying,
                own,
                w,
                j,
                bl,
                info,
                piece,
                epoch,
                bool(tm[2]),
            )
        # (a robot in the update keeps its entry from outside it: every value that entry
        # is made of is checked above, so it serves again once the robot is outside the
        # update in the same state -- after an E3 call that updates most of the fleet)

    def invert(d: dict[int, dict[int, int]]) -> dict[int, dict[int, int]]:
        # u -> {i: value} in update order, once, not one scan of every robot per stand-off
        inv: dict[int, dict[int, int]] = {}
        for i in update:
            for u, v in d.get(i, {}).items():
                inv.setdefault(u, {})[i] = v
        return inv

    inv = {"on_path": invert(onp)} if onp else {}
    inv.update(priced)
    inv["reach"] = so.by_standoff(update)

    def per(k: str, u: int) -> dict[int, int]:
        got = inv.get(k)  # each inverted dict goes to one stand-off: no copy
        return (got.get(u) or {}) if got else {}

    # a cluster's cells, a scan's claimed cells and a stand-off's visible cells as (x, y)
    # lists change only with X, X_t or the robot's cell
    if memo.get("X") is not fleet.X:
        memo["X"] = fleet.X
        memo["scans"] = {}
        memo["seen"] = {}
    scan_memo = memo["scans"]  # robot -> ScanInfo where it stands
    seen_memo = memo["seen"]  # cell -> the claimed cells seen from it, as (x, y)
    q_memo = memo.setdefault("clusters", {})  # (id, unresolved) -> ClusterInfo
    vis_memo = memo.setdefault("visible", {})  # (u, visible cells) -> visible as (x, y)
    if len(q_memo) > 4096:
        q_memo.clear()
    if len(vis_memo) > 65536:
        vis_memo.clear()
    seen_sets, X = fleet.vis.seen_sets, fleet.X
    # robot i's ScanInfo while it stands where it was made (`_dump.reuse_scans` compiled)
    if _dump is not None:
        scans, moved = _dump.reuse_scans(fleet.robots, scan_memo)
    else:
        scans, moved = [], []
        for i, r in enumerate(fleet.robots):
            si = scan_memo.get(i)
            kept = si is not None and si[0] == r.pos
            scans.append(si[1] if kept else None)
            if not kept:
                moved.append(i)
    for i in moved:
        pos = fleet.robots[i].pos
        seen = seen_memo.get(pos)
        if seen is None:
            seen = seen_memo[pos] = [xy(c) for c in sorted(seen_sets[pos] & X)]
        si = scan_memo[i] = (
            pos,
            ScanInfo.trusted(robot=i, position=xy(pos), claimed_seen=seen),
        )
        scans[i] = si[1]
    cinfo = []
    for q in unresolved_q:
        un = frozenset(q.cells & xt)
        ci = q_memo.get((q.id, un))
        if ci is None:
            ci = q_memo[(q.id, un)] = ClusterInfo.trusted(
                id=q.id,
                impact=q.impact,
                cells=[xy(c) for c in sorted(q.cells)],
                unresolved=[xy(c) for c in sorted(un)],
            )
        cinfo.append(ci)

    # X and X \ X_t as (x, y) lists: they change only with X and X_t
    got_x = memo.get("claim_xy")
    if got_x is None or got_x[0] is not X or got_x[1] is not xt:
        got_x = memo["claim_xy"] = (
            X,
            xt,
            [xy(c) for c in sorted(X)],
            [xy(c) for c in sorted(X - xt)],
        )
    claim_xy, observed_xy = got_x[2], got_x[3]

    def visible_xy(u: int) -> list[tuple[int, int]]:
        key = (u, so.visible[u])
        got = vis_memo.get(key)
        if got is None:
            got = vis_memo[key] = [xy(c) for c in sorted(so.visible[u])]
        return got

    record = VInput.trusted(
        t=fleet.t,
        event=event,
        rho=fleet.vis.rho,
        claim=claim_xy,
        observed=observed_xy,
        clusters=cinfo,
        robots=robots,
        scans=scans,
        standoffs=[
            StandoffInfo.trusted(
                cell=xy(u),
                visible=visible_xy(u),
                reach=per("reach", u),
                arrival=per("arrival", u),
                detour=per("detour", u),
                excess=per("excess", u),
                on_path=per("on_path", u),
            )
            for u in so.cells()
            if u in inv["reach"]
        ],
        update=sorted(update),
        busy_standoffs=[xy(c) for c in busy],
        exclude=[xy(c) for c in exclude],
    )
    memo["trajectory_json"] = (record, pieces) if digest else None
    return record


def _price_initial(
    so: Standoffs,
    routes: Routes,
    update: list[int],
    consequential: frozenset[int],
    pricing: str,
) -> dict[str, dict[int, dict[int, int]]]:
    """The initial call's ``arrival``, ``detour`` and ``excess`` as u -> {i: value} (robots
    in update order) over the feasible pairs whose stand-off sees a cell of an I(q) = 1
    cluster (only those are staffed now): each robot's row priced by `Routes.prices`,
    the rows laid into one array per kind and read back a stand-off at a time (a large
    fleet's initial call has millions of pairs: one dict insertion each, not a
    ``setdefault``)."""
    if not update:
        return {}
    us = [u for u in so.visible if not so.visible[u].isdisjoint(consequential)]
    dm = so.matrix(update, us)
    ok = dm < INF
    vals = routes.price_rows(update, us, dm, ok, pricing)
    okt = ok.T
    return {
        name: by_column(update, us, vals[kind].T, okt)
        for kind, name in enumerate(("arrival", "detour", "excess"))
    }


def _input_entry(fleet: Fleet, record: VInput) -> dict:
    """The trace's copy of V's input record: whole, or for large fleets (``Fleet.full_inputs``
    false) the SHA-256 of ``record.model_dump_json()`` and its size (docs/trace-format.md).
    The bytes are spliced from the trajectories' JSON when this record is the one
    `build_record` made last (`json_parts_spliced`: the same bytes, hashed piece by piece)."""
    if fleet.full_inputs:
        return {"input": record.model_dump(mode="json")}
    made = fleet._record_memo.get("trajectory_json")
    rows = fleet._record_memo.setdefault("rows_json", {})  # the rows of the last record
    parts = json_parts_spliced(record, made[1], rows) if made and made[0] is record else None
    if parts is None:
        parts = [record.model_dump_json().encode()]
    h = hashlib.sha256()
    for p in parts:
        h.update(p)
    return {"input_digest": h.hexdigest(), "input_bytes": sum(map(len, parts))}


class VAH:
    """Event-driven Verify-Adapt-Hold with a pluggable verification module."""

    def __init__(
        self,
        verifier: VerificationModule | None = None,
        verifier_name: str = "deterministic",
        on_path: bool = True,
        keep_safe: bool = True,
        pricing: str | None = None,
        prefer_prefix: bool = True,
        adapt_slack: int | None = None,
        lazy_on_path: bool = True,
        ghost: bool = True,
        lazy_replan: bool = True,
    ) -> None:
        """``on_path``: offer V the stand-offs each trusted trajectory reaches on its
        way (a verifier there keeps its trajectory); ``keep_safe``: a replan replaces
        a safe trajectory only when it has fewer moves and arrives no later;
        ``pricing``: "trusted" routes verifiers by their excess over the trusted plan,
        "legacy" by their detour (default: legacy for the ablation modules);
        ``prefer_prefix``: among equally good replans, take the one that follows the
        robot's previous trajectory longest (defers a detour until it is needed);
        ``adapt_slack``: lazy Adapt, an Adapt robot still on gamma_i keeps it while a
        detour costing at most this many moves over the shortest can still start
        (None: while any detour can; 0: the shortest detour, as a tie-break only);
        ``lazy_on_path`` (with unbounded slack): a verifier whose gamma_i reaches its
        stand-off past unresolved cells its own scans see first keeps gamma_i the
        same lazy way (planned on F minus X_t, following gamma_i while it can);
        ``ghost`` (with unbounded slack): a lazy robot's provisional detour is planned
        on the static map, and the others' reservation table holds its trusted
        trajectory instead (it expects the claim to be false), so a robot following it
        down an aisle does not force its detour to start before it can see the cell
        (docs/semantics.md, "Lazy Adapt"); ``lazy_replan`` (with unbounded slack): a
        lazy robot's replan that follows gamma_i longer than its current trajectory
        replaces it even when it is not shorter (cells resolved since move the last
        point from which its detour can start deeper)."""
        self.V: VerificationModule = (
            verifier if verifier is not None else VERIFIERS.make(verifier_name)
        )
        self.fallback = DeterministicVerifier()
        self.on_path = on_path
        self.keep_safe = keep_safe
        self.prefer_prefix = prefer_prefix
        self.adapt_slack = LAZY if adapt_slack is None else adapt_slack
        self.lazy_on_path = lazy_on_path and self.adapt_slack >= LAZY
        self.ghost = ghost and self.adapt_slack >= LAZY
        self.lazy_replan = lazy_replan and self.adapt_slack >= LAZY
        legacy = verifier is None and verifier_name in (
            "deterministic-min-time",
            "deterministic-detour",
        )
        self.pricing = pricing or ("legacy" if legacy else "trusted")
        self.walking: set[int] = set()  # verifiers keeping their trajectory to an on-path stand-off
        self.calls: list[dict] = []
        self.active: dict[int, frozenset[int]] = {}  # verifier -> W_i
        self.close_done: set[tuple] = set()
        self.exhausted = False
        self.stale_steps: dict[int, int] = {}
        self.retries: dict[int, int] = {}
        self.excluded: dict[int, set[int]] = {}
        self.given_up: set[int] = set()  # cells whose verifier gave its watch up: E3 skips them
        self.aside: dict[int, int] = {}  # robot -> the cell it rests on instead of a station
        self._cell_sets: dict[int, tuple[tuple[int, ...], frozenset[int]]] = {}  # `_meets`

    # -- V calls -----------------------------------------------------------------
    rules = staticmethod(validate)  # the rules every answer is checked by (vah-plus has its own)

    def build(
        self, fleet: Fleet, event: str, update: list[int], exclude: tuple[int, ...] = ()
    ) -> VInput:
        return build_record(
            fleet,
            event,
            update,
            exclude,
            self.on_path,
            self.pricing,
            self.adapt_slack,
            self.lazy_on_path,
        )

    def call(
        self, fleet: Fleet, event: str, update: list[int], exclude: tuple[int, ...] = ()
    ) -> VAnswer:
        record = self.build(fleet, event, update, exclude)
        self._record = record
        module = getattr(self.V, "name", type(self.V).__name__)
        answer = self.V.assign(record)
        # an LLM module's attempts and own fallback
        inner = dict(getattr(self.V, "last_call", None) or {})
        violations = self.rules(record, answer)
        fallback = False
        if violations:
            fallback = True
            fleet.counters["invalid_answers"] = fleet.counters.get("invalid_answers", 0) + 1
            answer = self.fallback.assign(record)
            again = self.rules(record, answer)
            if again:
                raise VerificationError(
                    f"the deterministic module broke its own rules at t={fleet.t}: "
                    + "; ".join(map(str, again)),
                    again,
                )
        k = len(self.calls)
        # no wall time here: traces are byte-identical across runs
        self.calls.append(
            {
                "t": fleet.t,
                "event": event,
                "robots": sorted(update),
                "module": module,
                **_input_entry(fleet, record),
                "answer": answer.model_dump(mode="json"),
                "valid": not violations,
                "violations": [v.as_dict() for v in violations],
                **inner,
                "fallback": fallback or bool(inner.get("fallback")),
            }
        )
        fleet.counters["verifier_calls"] = fleet.counters.get("verifier_calls", 0) + 1
        fleet.log("verify", call=k, event=event, robots=sorted(update))
        return answer

    def apply(self, fleet: Fleet, answer: VAnswer) -> list[int]:
        """Merge the answer into the retained assignments; returns robots to replan."""
        g = fleet.grid
        todo = []
        onp = {tuple(s.cell): s.on_path for s in self._record.standoffs}
        need: frozenset[int] | None = None  # `needed_stations`, once a robot rests
        for a in answer.assignments:
            i = a.robot
            r = fleet.robots[i]
            r.standoff = None
            r.watch = None
            self.active.pop(i, None)
            self.walking.discard(i)
            fleet.lazy.discard(i)
            if ROLE[a.role] == Role.VERIFY:
                # validated: a Verify names its stand-off; Cell fields are tuples (pydantic)
                assert a.standoff is not None
                u = g.id(a.standoff)
                w = frozenset(g.id(c) for c in a.watch)
                r.role, r.standoff, r.watch = Role.VERIFY, u, w
                r.belief = UNRESOLVED
                self.active[i] = w
                k = onp.get(tuple(a.standoff), {}).get(i)
                if k is not None and not r.delivered:
                    first = _first_unresolved(fleet, i)
                    if first is None or first > k:
                        # on its way: gamma_i reaches u before any unresolved cell; keep it
                        self.walking.add(i)
                        fleet.keep_for_job(i)
                        continue
                    # on its way past cells it sees first: gamma_i is kept lazily (planned
                    # on F minus X_t to u then the job, following gamma_i while it can)
                    fleet.lazy.add(i)
                    r.purpose, r.targets = STANDOFF, self._via_on_path(fleet, i, u, k)
                    todo.append(i)
                    continue
                _, _, wps, _ = via_route(fleet, i, u, pricing=self.pricing)
                r.purpose, r.targets = STANDOFF, wps
                todo.append(i)
            elif ROLE[a.role] == Role.HOLD:
                r.belief = TRUTH
                r.role = Role.IDLE if r.delivered else Role.HOLD
            elif r.delivered:  # Rest, or Adapt with nothing left: rests where it stands
                r.belief = UNRESOLVED
                r.role = Role.REST if ROLE[a.role] == Role.REST else Role.IDLE
                if need is None:  # no answer changes a job's progress
                    need = needed_stations(fleet)
                if self.rest(fleet, i, need):
                    todo.append(i)
            else:
                r.role = Role.ADAPT
                r.belief = UNRESOLVED
                fleet.set_target(i, JOB)
                todo.append(i)
        return todo

    @staticmethod
    def _via_on_path(fleet: Fleet, i: int, u: int, k: int) -> tuple[int, ...]:
        """Robot i's waypoints when gamma_i reaches stand-off u after k steps: u before
        its pickup when gamma_i meets u first, else between pickup and drop-off."""
        job = fleet.job_waypoints(i)
        cells = fleet.robots[i].plan.suffix(fleet.t).cells
        if len(job) == 2 and job[0] in cells[:k]:
            return (job[0], u, job[1])
        return (u, *job)

    def _order(self, fleet: Fleet, robots) -> list[int]:
        rs = set(robots)
        robots = fleet.robots
        return sorted(i for i in rs if robots[i].role == Role.VERIFY) + sorted(
            i for i in rs if robots[i].role != Role.VERIFY
        )

    def _movers(self, fleet: Fleet) -> list[int]:
        return self._order(
            fleet,
            [
                i
                for i, r in enumerate(fleet.robots)
                if r.belief == UNRESOLVED and r.purpose != IDLE and i not in self.walking
            ],
        )

    def _concerned(self, fleet: Fleet, movers: list[int], seen: frozenset[int]) -> list[int]:
        """Large fleets (``Fleet.local_replans``): the movers a scan that resolved ``seen``
        can concern -- robots whose targets changed, robots whose trajectory from t meets
        a seen cell, lazy robots whose trusted trajectory does (they may follow gamma_i
        longer), and robots for which a route through a seen cell could be shorter than
        their trajectory and than every static route they had before the scan: the
        shortest route with the movers' walls (X_t and known real cells) is shorter than
        both, which a lower bound screens first (the distance to and from the cell on
        the leg through it, the other legs wall-free). The others, verifiers
        included, keep their trajectories (docs/semantics.md, "Planner for large
        fleets")."""
        g, t = fleet.grid, fleet.t
        walls = fleet.unresolved() | fleet.known_real  # every mover's walls (UNRESOLVED)
        maps: list[Sequence[int]] = [g.distances(c, walls) for c in sorted(seen) if c not in walls]
        real = bool(maps)
        if not maps:
            maps = [[INF] * g.size]  # no route passes a seen cell
        before = walls | seen
        out = set()
        check = []
        rs = fleet.robots
        # the same screening in C, one pass over the movers (which takes up to 15 targets)
        if _dump is not None and all(len(rs[i].targets) < 16 for i in movers):
            static = {b: g.static_map(b) for i in movers for b in rs[i].targets}
            codes, mv = _dump.screen(
                rs, movers, t, seen, fleet.trusted or None, maps if real else [], static, g.size
            )
            for i, code, moves in zip(movers, codes, mv, strict=True):
                if code == 1 or (code in (2, 3) and fleet._reference(i, rs[i].plan.suffix(t))[1]):
                    out.add(i)
                elif code >= 3:
                    check.append((i, (rs[i].pos, *rs[i].targets), moves))
            movers_py: list[int] = []
        else:
            movers_py = movers
        sets = self._cell_sets
        for i in movers_py:
            r = fleet.robots[i]
            if r.planned_for != r.targets:
                out.add(i)
                continue
            if _meets(r.plan, t, seen, sets) or (
                fleet.trusted
                and _meets(fleet.trusted[i], t, seen, sets)
                and fleet._reference(i, r.plan.suffix(t))[1]  # lazy: its replans follow gamma_i
            ):
                out.add(i)
                continue
            moves = fleet.moves_left(i)
            if _via_bound(g, r.pos, r.targets, maps) < moves:
                check.append((i, (r.pos, *r.targets), moves))
            # else no route through a seen cell is shorter than the trajectory
        # per leg: the shortest route before the scan (walls | seen), and now, the
        # shorter of that and the best one through a seen cell (exact). A cell many legs
        # end on (a pickup) gets one BFS map, the other legs a point-to-point search.
        ends = Counter(c for _, legs, _ in check for c in legs)
        hubs = {c for c, k in ends.items() if k >= HUB_LEGS}
        for i, legs, moves in check:
            fb, fn = _route_lengths(g, legs, before, maps, hubs)
            if fn < moves and fn < fb:
                out.add(i)
        return [i for i in movers if i in out]

    def _check_walking(self, fleet: Fleet) -> list[int]:
        """An on-path verifier whose trajectory was changed (by the guard, say) no longer
        passes its stand-off: it goes there as any verifier does."""
        out = []
        for i in sorted(self.walking):
            u = fleet.robots[i].standoff
            if (
                i in fleet.step.changed
                and u is not None
                and u not in fleet.robots[i].plan.suffix(fleet.t).cells
            ):
                self.walking.discard(i)
                _, _, wps, _ = via_route(fleet, i, u, pricing=self.pricing)
                fleet.robots[i].purpose = STANDOFF
                fleet.robots[i].targets = wps
                out.append(i)
        return out

    # -- the method ------------------------------------------------------------------
    def begin(self, fleet: Fleet) -> None:
        fleet.extra["verifier_calls"] = self.calls
        answer = self.call(fleet, "initial", list(range(fleet.n)))
        todo = self.apply(fleet, answer)
        fleet.keep_safe = self.keep_safe
        fleet.prefer_prefix = self.prefer_prefix
        fleet.adapt_slack = self.adapt_slack
        fleet.ghost_lazy = self.ghost
        fleet.lazy_deeper = self.lazy_replan
        fleet.plan(self._order(fleet, todo), fresh=todo)

    def on_claim(self, fleet: Fleet, cells: frozenset[int], t: int) -> None:
        """A later claim (repeated claims): a new initial call over the clusters
        no verifier in flight watches whole (the new ones first of all), for every robot
        but those verifiers, who keep their assignments, and Hold robots whose first
        unresolved cell such a verifier watches. A verifier whose stand-off the new
        cells cut off is not in flight any more: it is asked again too."""
        # a verifier whose stand-off the new cells cut off is asked again, like the others
        keep = {
            i
            for i in self.active
            for u in (fleet.robots[i].standoff,)
            if u is None or fleet.reachable(i, (u,))
        }
        watched = frozenset().union(*(self.active[i] for i in keep)) if keep else frozenset()
        xt = fleet.Xt
        for i, r in enumerate(fleet.robots):
            k = _K(fleet, i) if r.role == Role.HOLD else None
            if k is not None and r.plan.suffix(t).cells[k] in watched:
                keep.add(i)
        self.exhausted = False
        update = [i for i in range(fleet.n) if i not in keep]
        if not update:
            return
        open_q = [q for q in fleet.extra["clusters"] if (q.cells & xt) - watched]
        todo = self.apply(fleet, self._call_on(fleet, "initial", update, open_q))
        fleet.plan(self._order(fleet, set(todo) | set(self._movers(fleet))), fresh=todo)

    def rest(self, fleet: Fleet, i: int, need: frozenset[int] | None = None) -> bool:
        """Robot i has no job left: it rests where it stands (SPEC), unless that is a
        station a job still needs (`needed_stations`). Parked there for good, it would
        keep that job from ever being delivered (Kill claims on the small map: 3 of 16
        runs with 50 or 100 robots ran to the step limit, each with an idle robot that
        the close event had sent out resting on the last robot's drop-off). It then goes
        to the nearest cell it can reach that is no such station, no claimed cell and
        no other robot's last cell, and from which it walls in no robot that can reach
        its targets now (ties by cell id; the first `ASIDE_TRIES` such cells are
        checked, else the nearest), and rests there. True: it moves (replan it).
        ``need``: `needed_stations` when the caller has it (one answer rests hundreds)."""
        r = fleet.robots[i]
        self.aside.pop(i, None)
        if need is None:
            need = needed_stations(fleet)
        if r.pos in need:
            pk = fleet.parked_cells() - {r.pos}
            avoid = need | fleet.Xt | pk | {o.plan.cells[-1] for o in fleet.robots if o is not r}
            d = fleet.grid.distances(r.pos, frozenset(fleet.Xt | fleet.known_real | pk))
            # the cells it can reach, not in avoid, nearest first (ties by cell id: stable)
            dn = np.frombuffer(d, dtype=np.int32)
            ok = dn < INF
            ok[np.fromiter(avoid, dtype=np.int64, count=len(avoid))] = False
            cand = np.flatnonzero(ok)
            spots = cand[np.argsort(dn[cand], kind="stable")[:ASIDE_TRIES]].tolist()
            if spots:
                # the robots with a job that can reach it now, with i parked elsewhere
                others = [j for j in fleet.active() if j != i and fleet.reachable(j, parked=pk)]
                c = spots[0]
                for x in spots:
                    px = pk | {x}
                    if all(fleet.reachable(j, parked=px) for j in others):
                        c = x
                        break
                self.aside[i] = c
                fleet.set_target(i, STANDOFF, (c,))
                fleet.log("rest_aside", robot=i, cell=list(fleet.grid.cell(c)))
                return True
        fleet.set_target(i, IDLE)
        return False

    def _arrived_aside(self, fleet: Fleet) -> None:
        """A robot sent aside (`rest`) rests once it stands on its cell."""
        for i, c in list(self.aside.items()):
            if fleet.robots[i].pos == c:
                del self.aside[i]
                fleet.set_target(i, IDLE)

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        if self.aside:
            self._arrived_aside(fleet)
        for e in fleet.step.events:
            if e["type"] == "delivered":
                r = fleet.robots[e["robot"]]
                r.role = Role.IDLE
                r.belief = UNRESOLVED
                if not fleet.all_delivered():
                    fleet.log("E2", robots=[e["robot"]])
        replan: set[int] = set()
        if seen:
            done = [i for i, w in sorted(self.active.items()) if not (w & fleet.Xt)]
            if done:
                for i in done:
                    fleet.log("E1", robots=[i])
                    replan.update(self.apply(fleet, self.call(fleet, "E1", [i])))
            else:
                sp = fleet.vis.seen_sets
                fleet.log("E0", robots=[i for i, r in enumerate(fleet.robots) if sp[r.pos] & seen])
            self.exhausted = False
            movers = self._movers(fleet)
            if fleet.local_replans:
                movers = self._concerned(fleet, movers, seen)
            replan.update(movers)
        replan.update(self._check_walking(fleet))
        replan.update(self._retry_stuck(fleet))
        replan.update(self._close(fleet))
        if replan:
            fleet.plan(self._order(fleet, replan))

    def _close(self, fleet: Fleet) -> list[int]:
        """E3: X_t non-empty and (J_t empty or J_t^blocked non-empty)."""
        if not fleet.Xt:
            return []
        xt = fleet.unresolved()
        jobs = fleet.job_table()  # J_t: every active robot, with its job's waypoints
        pk = fleet.parked_cells()
        blocked = fleet.unreachable(jobs.items(), xt, pk)
        if jobs and not blocked:
            return []
        idle = [i for i, r in enumerate(fleet.robots) if r.purpose == IDLE and i not in self.active]
        upd = idle or [i for i in blocked if i not in self.active]
        key = (tuple(sorted(xt)), tuple(upd), tuple(blocked))
        if not upd or key in self.close_done:
            self.exhausted = not self.active
            return []
        every = fleet.extra["clusters"]
        targets = [q for q in every if (q.cells & xt) - self.given_up] if self.given_up else every
        if self.given_up and not targets:  # only cells no verifier could reach are left
            self.exhausted = not self.active
            return []
        self.close_done.add(key)
        fleet.log("E3", robots=upd, blocked=blocked)
        answer = self._call_on(fleet, "E3", upd, targets)
        if not any(ROLE[a.role] == Role.VERIFY for a in answer.assignments) and not self.active:
            self.exhausted = True
        return self.apply(fleet, answer)

    def _call_on(self, fleet: Fleet, event: str, robots: list[int], clusters: list) -> VAnswer:
        """`call` with only ``clusters`` in the record (it reads ``fleet.extra``)."""
        every = fleet.extra["clusters"]
        fleet.extra["clusters"] = clusters
        try:
            return self.call(fleet, event, robots)
        finally:
            fleet.extra["clusters"] = every

    @staticmethod
    def _parked_in(fleet: Fleet, i: int, parked: frozenset[int] | None = None) -> bool:
        """Does robot i wait because robots parked since its targets were chosen wall
        them in (reachable with its walls alone, not with parked robots too)?
        ``parked``: `Fleet.parked_cells()`, when the caller has it."""
        r = fleet.robots[i]
        if not r.targets or fleet.reachable(i, parked=parked):
            return False
        lab = fleet.regions(fleet.walls(i))
        a = lab[r.pos]
        return bool(a) and all(lab[g] == a for g in r.targets)

    def _retry_stuck(self, fleet: Fleet) -> list[int]:
        """A verifier that cannot be planned goes back to V (bounded): one whose replan
        failed (stale), or one whose stand-off robots parked around since V chose it (it
        waits, and would otherwise stay active forever). One still stuck once its
        retries are spent gives its watch up: it goes on as an Adapt robot (its cells
        stay unresolved), so the run can end."""
        out = []
        pk = None  # the parked cells, until an answer is applied (it may park a robot)
        for i in sorted(self.active):
            if i not in fleet.stale and pk is None:
                pk = fleet.parked_cells()
            if i in fleet.stale or self._parked_in(fleet, i, pk):
                self.stale_steps[i] = self.stale_steps.get(i, 0) + 1
            else:
                self.stale_steps[i] = 0
            if self.stale_steps[i] < 3:
                continue
            self.stale_steps[i] = 0
            if self.retries.get(i, 0) >= MAX_RETRIES:
                fleet.counters["verifier_giveups"] = fleet.counters.get("verifier_giveups", 0) + 1
                fleet.log("verifier_gave_up", robot=i)
                self.given_up |= fleet.robots[i].watch or frozenset()
                out.extend(
                    self.apply(fleet, VAnswer(assignments=[Assignment(robot=i, role="Adapt")]))
                )
                pk = None
            else:
                self.retries[i] = self.retries.get(i, 0) + 1
                ex = self.excluded.setdefault(i, set())
                if (failed := fleet.robots[i].standoff) is not None:
                    ex.add(failed)
                fleet.counters["verifier_retries"] = fleet.counters.get("verifier_retries", 0) + 1
                out.extend(self.apply(fleet, self.call(fleet, "retry", [i], tuple(sorted(ex)))))
                pk = None
        return out

    def finished(self, fleet: Fleet) -> bool:
        if self.active:
            return False
        return not fleet.Xt or self.exhausted


METHODS.register(
    "vah", "Verify-Adapt-Hold: V assigns roles; events E0-E3 update them", VAH, verifies=True
)
