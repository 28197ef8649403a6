"""The deterministic verification module, the embedded default (no network).

It obeys every rule of Methodology / Verify-Adapt-Hold Assignment. On the initial
call each unresolved I(q) = 1 cluster gets a dedicated verifier whose watch set
holds all its unresolved cells, seen from one reachable stand-off (stand-offs
distinct). Verifiers are chosen to minimise the fleet's expected excess over its
trusted plan (``objective="excess"``, the default): each verifier's extra moves
over its trusted trajectory (0 when it passes a stand-off on its way) plus the
Adapt cost of every robot the resulting T forces to Adapt, with one exact
assignment (scipy's Hungarian solver) per candidate T. A forced Adapt costs 0 when
the robot's own scan sees its first unresolved cell before its detour must start
(``sees_first <= detour_by`` in the record: VAH's lazy Adapt; ``lazy=False`` prices
every forced Adapt at its ``adapt_cost``). The former objectives stay
as ablation modules: ``deterministic-min-time`` (T first, then the total detour)
and ``deterministic-detour`` (the detour first). A cluster that no single
stand-off sees whole is covered by the cheapest two or three stand-offs and
reported in the answer. Non-verifiers Hold when K_i > T (and their first
unresolved cell is watched), else Adapt. E1 returns Adapt; E3 sends robots (idle
first) to the clusters that block a mission, or to every unresolved cluster once
every job is delivered (at most one robot per I(q) = 0 cluster), and Rest to the
others.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from vah.verification.record import Assignment, ClusterInfo, VAnswer, VInput
from vah.verification.roles import Role
from vah.world.lsap import linear_sum_assignment

_BIG = 1e9


def _cells(cs) -> frozenset[tuple]:
    return frozenset(tuple(c) for c in cs)


def _excess_events(so: dict, tasks, robots: list[int]):
    """The events of `DeterministicVerifier._match_excess`, as arrays: each (task a,
    robot column b) pair's options (travel d, cost c, stand-off u) -- (k, 0, u) when u is
    on the robot's way, else (``arrival``, ``excess`` else ``detour``, u), over the robots
    u's ``reach`` holds -- ordered by (d, c, u); an option is an event when its key
    (c, d, u) is below every earlier option's of its pair, i.e. its c is below theirs
    (the same running best the loop over options keeps). Returns None without options,
    else (sorted distinct travels of every option, start of each bound's events in the
    arrays below plus their end, task, column, cost and index in ``cells`` of each event,
    ``cells``: the stand-offs sorted). At most one event per pair and bound: a later
    option of the same d has no smaller c."""
    cells = sorted({u for _, allowed, _ in tasks for u in allowed})
    rank = {u: k for k, u in enumerate(cells)}
    n = max(robots) + 1
    col = np.full(n, -1, dtype=np.int64)
    col[np.asarray(robots, dtype=np.int64)] = np.arange(len(robots))
    per_u: dict[tuple, tuple] = {}  # u -> (column, d, c) of its options

    def scatter(base: np.ndarray, m: dict) -> None:
        if m:
            k = np.fromiter(m.keys(), np.int64, len(m))
            keep = (k >= 0) & (k < n)  # (other ids are no robot of the matching)
            base[k[keep]] = np.fromiter(m.values(), np.int64, len(m))[keep]

    def options(u: tuple) -> tuple:
        got = per_u.get(u)
        if got is None:
            s = so[u]
            reach = s.reach
            r = np.fromiter(reach.keys(), np.int64, len(reach))
            d_u = np.fromiter(reach.values(), np.int64, len(reach))
            inn = (r >= 0) & (r < n)
            r, d_u = r[inn], d_u[inn]
            b = col[r]
            mine = b >= 0
            r, d_u, b = r[mine], d_u[mine], b[mine]
            full = np.zeros(n, dtype=np.int64)
            full[r] = d_u
            d, c = full.copy(), full.copy()
            scatter(d, s.arrival)
            scatter(c, s.detour)
            scatter(c, s.excess)
            if s.on_path:
                scatter(d, s.on_path)
                on = np.zeros(n, dtype=bool)
                scatter_keys = np.fromiter(s.on_path.keys(), np.int64, len(s.on_path))
                on[scatter_keys[(scatter_keys >= 0) & (scatter_keys < n)]] = True
                c[on] = 0
            got = per_u[u] = (b, d[r], c[r])
        return got

    parts = []
    for a, (_, allowed, _) in enumerate(tasks):
        got = [(options(u), rank[u]) for u in allowed]
        got = [(o, k) for o, k in got if len(o[0])]
        if not got:
            continue
        b = np.concatenate([o[0] for o, _ in got])
        d = np.concatenate([o[1] for o, _ in got])
        c = np.concatenate([o[2] for o, _ in got])
        uk = np.concatenate([np.full(len(o[0]), k, dtype=np.int64) for o, k in got])
        order = np.lexsort((uk, c, d, b))
        b, d, c, uk = b[order], d[order], c[order], uk[order]
        # the running min of c within each column's run: c shifted below every earlier
        # column's values, so one running min over the whole array restarts at each
        span = int(c.max() - c.min()) + 1
        v = (c - c.min()) - b * span
        before = np.minimum.accumulate(v)
        new = np.empty(len(v), dtype=bool)
        new[0] = True
        new[1:] = v[1:] < before[:-1]
        parts.append((d, d[new], np.full(int(new.sum()), a), b[new], c[new], uk[new]))
    if not parts:
        return None
    bounds = np.unique(np.concatenate([p[0] for p in parts]))
    ed, ea, eb, ec, eu = (np.concatenate([p[k] for p in parts]) for k in range(1, 6))
    order = np.argsort(ed, kind="stable")
    ed, ea, eb, ec, eu = ed[order], ea[order], eb[order], ec[order], eu[order]
    at = np.searchsorted(ed, bounds, side="left").tolist() + [len(ed)]
    return bounds.tolist(), at, ea, eb, ec, eu, cells


def _least_cost(s, rs: set[int]) -> int | None:
    """min of ``s.cost(r)`` over the robots of ``rs`` in ``s.reach`` (None: none): 0
    when one of them passes u on its way, else the least ``excess`` (else ``detour``,
    else d_i(u)), with the dicts read once."""
    onp = s.on_path
    if onp and any(r in rs and r in s.reach for r in onp):
        return 0
    exc, det = s.excess, s.detour
    return min(
        (exc.get(r, det.get(r, d)) for r, d in s.reach.items() if r in rs),
        default=None,
    )


class DeterministicVerifier:
    """``objective``: "excess" minimises the fleet's expected excess moves over its
    trusted plan (the default); "time" minimises T first, then the total detour;
    "detour" minimises the total detour first, then T."""

    name = "deterministic"

    def __init__(self, objective: str = "excess", lazy: bool = True) -> None:
        if objective not in ("excess", "time", "detour"):
            from vah.errors import ConfigError

            raise ConfigError(
                f"verifier objective must be 'excess', 'time' or 'detour', got {objective!r}"
            )
        self.objective = objective
        # price an Adapt robot at 0 when it sees its first cell before its detour must start
        self.lazy = lazy
        # Assignment(robot, role) without stand-off: the same frozen value in every answer
        self._plains: dict[tuple[int, str], Assignment] = {}
        self.name = {
            "excess": "deterministic",
            "time": "deterministic-min-time",
            "detour": "deterministic-detour",
        }[objective]

    def _plain(self, robot: int, role: Role) -> Assignment:
        """``Assignment(robot=robot, role=role)``, made once per robot and role (a close
        answers every idle robot of a large fleet, a call after call)."""
        got = self._plains.get((robot, role))
        if got is None:
            got = self._plains[(robot, role)] = Assignment(robot=robot, role=role)
        return got

    def assign(self, record: VInput) -> VAnswer:
        if record.event == "initial":
            return self._initial(record)
        if record.event == "E1":
            return VAnswer(assignments=[self._plain(r, Role.ADAPT) for r in record.update])
        if record.event == "E3":
            return self._close(record)
        return self._retry(record)

    # -- initial call ------------------------------------------------------------
    def _tasks(
        self,
        record: VInput,
        clusters: list[ClusterInfo],
        robots: list[int],
        notes: list[str],
        split: list[int],
    ):
        """(cluster id, allowed stand-offs, watch cells) per needed verifier."""
        busy = _cells(record.busy_standoffs) | _cells(record.exclude)
        so = [
            s
            for s in record.standoffs
            if tuple(s.cell) not in busy and any(r in s.reach for r in robots)
        ]
        vis = {tuple(s.cell): _cells(s.visible) for s in so}
        tasks = []
        least: dict[tuple, int | None] = {}  # `_cheap_cover`'s stand-off prices, per call
        for q in clusters:
            targets = _cells(q.unresolved)
            whole = [u for u, v in vis.items() if targets <= v]
            if whole:
                tasks.append((q.id, whole, targets))
                continue
            seeable = (
                frozenset().union(*(v & targets for v in vis.values())) if vis else frozenset()
            )
            if not seeable:
                notes.append(f"cluster {q.id}: no reachable stand-off sees any of its cells")
                continue
            cover = (
                self._cheap_cover(so, vis, seeable, robots, least)
                if self.objective == "excess"
                else None
            )
            cover = cover or self._min_cover(vis, seeable)
            split.append(q.id)
            notes.append(
                f"cluster {q.id}: no single stand-off sees all {len(targets)} unresolved cells; "
                f"covered by {len(cover)} verifiers"
                + ("" if seeable == targets else f", {len(targets - seeable)} cell(s) unseeable")
            )
            for u in cover:
                piece = vis[u] & seeable
                # any stand-off that sees the same piece may serve it
                alts = (
                    [u] + sorted(x for x, v in vis.items() if x != u and piece <= v)
                    if self.objective == "excess"
                    else [u]
                )
                tasks.append((q.id, alts, piece))
        return tasks

    @staticmethod
    def _cheap_cover(
        so,
        vis: dict[tuple, frozenset],
        targets: frozenset,
        robots: list[int],
        least: dict[tuple, int | None],
    ) -> list[tuple] | None:
        """A cover of a split cluster by 2 or 3 stand-offs of least total cost, each
        priced by its cheapest robot (its expected excess, 0 on the way). ``least``:
        each stand-off's price (None: no robot of ``robots``), kept across the clusters
        of one call (the same robots)."""
        rs = set(robots)
        weight = {}
        for s in so:
            u = tuple(s.cell)
            if vis[u] & targets:
                if u in least:
                    w = least[u]
                else:
                    w = least[u] = _least_cost(s, rs)
                if w is not None:
                    weight[u] = w
        useful = sorted(weight, key=lambda u: (weight[u], -len(vis[u] & targets), u))[:30]
        best = None
        for k in (2, 3):
            for combo in combinations(useful, k):
                if frozenset().union(*(vis[u] for u in combo)) >= targets:
                    key = (sum(weight[u] for u in combo), k, combo)
                    if best is None or key < best:
                        best = key
        return list(best[2]) if best else None

    @staticmethod
    def _min_cover(vis: dict[tuple, frozenset], targets: frozenset) -> list[tuple]:
        useful = sorted(
            (u for u, v in vis.items() if v & targets), key=lambda u: (-len(vis[u] & targets), u)
        )[:40]
        for k in range(1, 4):
            for combo in combinations(useful, k):
                if frozenset().union(*(vis[u] for u in combo)) >= targets:
                    return list(combo)
        left, out = set(targets), []
        while left:
            u = max(useful, key=lambda u: (len(vis[u] & left), [-x for x in u]))
            out.append(u)
            left -= vis[u]
        return out

    def _match(self, record: VInput, tasks, robots: list[int]) -> dict[int, tuple[int, tuple]]:
        """task index -> (robot, stand-off), by ``objective``."""
        if not tasks or not robots:
            return {}
        if self.objective == "excess":
            return self._match_excess(record, tasks, robots)
        so = {tuple(s.cell): s for s in record.standoffs}

        def legacy_cost(s, r: int) -> int:
            return 0 if r in s.on_path else s.detour.get(r, s.reach[r])

        # best stand-off per (task, robot) under a travel bound T
        def table(T: float):
            cost = np.full((len(tasks), len(robots)), _BIG)
            pick: dict[tuple[int, int], tuple] = {}
            for a, (_, allowed, _) in enumerate(tasks):
                for b, r in enumerate(robots):
                    best = None
                    for u in allowed:
                        s = so[u]
                        if r not in s.reach:
                            continue
                        d = s.travel(r)
                        if d > T:
                            continue
                        key = (legacy_cost(s, r), d, u)
                        if best is None or key < best:
                            best = key
                    if best is not None:
                        cost[a, b] = best[0]
                        pick[(a, b)] = best[2]
            return cost, pick

        def solve(T: float):
            cost, pick = table(T)
            rows, cols = linear_sum_assignment(cost)
            got = {
                int(a): (robots[int(b)], pick[(int(a), int(b))])
                for a, b in zip(rows, cols, strict=True)
                if cost[a, b] < _BIG
            }
            return got

        full = solve(float("inf"))
        target = len(full)
        if self.objective == "detour":
            return self._distinct(so, tasks, full, legacy_cost)
        ds = sorted({so[u].travel(r) for t in tasks for u in t[1] for r in so[u].reach})
        lo, hi = 0, len(ds) - 1
        while lo < hi:  # smallest T that still staffs as many tasks
            mid = (lo + hi) // 2
            if len(solve(ds[mid])) >= target:
                hi = mid
            else:
                lo = mid + 1
        got = solve(ds[lo]) if ds else full
        return self._distinct(so, tasks, got, legacy_cost)

    def _match_excess(
        self, record: VInput, tasks, robots: list[int]
    ) -> dict[int, tuple[int, tuple]]:
        """Least expected excess of the fleet over its trusted plan: for every candidate
        bound T (each distinct travel time), one Hungarian assignment of verifiers to
        tasks (optimal for its pair costs), each pair priced by the verifier's excess
        minus the Adapt cost it would otherwise pay at T; each bound's answer is then
        scored exactly -- verifiers' excess plus the Adapt cost of every robot its
        actual T forces to Adapt (K_i <= T, or its first cell left unwatched) -- and the
        best kept. As many tasks as possible are staffed first; ties go to the smaller
        T. (Stand-offs are made distinct after each assignment, which can cost a little
        optimality when two tasks want the same stand-off.)"""
        so = {tuple(s.cell): s for s in record.standoffs}
        info = {r.id: r for r in record.robots}
        watch_all = frozenset().union(*(t[2] for t in tasks))

        def forced(r: int, T: int, watched) -> int:
            ri = info[r]
            if ri.delivered or ri.K is None:
                return 0
            if ri.K <= T or tuple(ri.trajectory[ri.K]) not in watched:
                if (
                    self.lazy
                    and ri.sees_first is not None
                    and ri.detour_by is not None
                    and ri.sees_first <= ri.detour_by
                ):
                    return 0  # a lazy Adapt sees the cell itself before its detour must start
                return ri.adapt_cost or 0
            return 0

        # per (task, robot): its options by travel; the pair's entry (its best option so
        # far as (cost, travel, u)) changes only where that running best does, so only
        # those options are events; every option's travel time is a bound
        ev = _excess_events(so, tasks, robots)
        if ev is None:
            return {}
        bounds, ev_at, ev_a, ev_b, ev_c, ev_u, cells = ev
        large = 1e7  # staffing a task outweighs any cost
        best_key, best_got = None, {}
        # The matrices of the per-T loop, built incrementally (the same numbers: a pair's
        # best option changes only at its own travel times, and forced(r, T, watch_all)
        # depends on the robot, not the task): with hundreds of bounds and robots a
        # rebuild of every pair per bound was most of a large fleet's initial call.
        # forced(r, T, watch_all) is f_past where K_r <= T, else f_below
        f_below = np.array([forced(r, -1, watch_all) for r in robots], dtype=np.float64)
        f_past = np.array([forced(r, 1 << 60, watch_all) for r in robots], dtype=np.float64)
        k_at = np.array(
            [
                info[r].K if info[r].K is not None and not info[r].delivered else np.inf
                for r in robots
            ]
        )
        # forced(r, T, watched) is positive only for the robots of ``owed``, where it is
        # their value once K_r <= T or their first unresolved cell is unwatched: each
        # answer's score sums those, not forced() over every robot
        owed = []
        for r in robots:
            v = forced(r, 1 << 60, frozenset())
            if v:
                ri = info[r]
                assert ri.K is not None  # (forced is 0 without one)
                owed.append((r, ri.K, tuple(ri.trajectory[ri.K]), v))
        scored: set[tuple] = set()
        part = np.zeros((len(tasks), len(robots)))  # c of each available pair
        avail = np.zeros((len(tasks), len(robots)), dtype=bool)
        pick = np.zeros((len(tasks), len(robots)), dtype=np.intp)  # u of each, by index
        for k, T in enumerate(bounds):
            at = slice(ev_at[k], ev_at[k + 1])  # (one event per pair and bound)
            ea, eb = ev_a[at], ev_b[at]
            part[ea, eb] = ev_c[at]
            avail[ea, eb] = True
            pick[ea, eb] = ev_u[at]
            f = np.where(k_at <= T, f_past, f_below)
            cost = np.where(avail, part - f[None, :] - large, 0.0)
            rows, cols = linear_sum_assignment(cost)
            taken = avail[rows, cols]
            got = {
                a: (robots[b], cells[u])
                for a, b, u in zip(
                    rows[taken].tolist(),
                    cols[taken].tolist(),
                    pick[rows[taken], cols[taken]].tolist(),
                    strict=True,
                )
            }
            got = self._distinct(so, tasks, got, lambda s, r: s.cost(r))
            sig = tuple(sorted(got.items()))
            if sig in scored:  # the same answer scores the same: never strictly better
                continue
            scored.add(sig)
            verifiers = {r for r, _ in got.values()}
            watched = frozenset().union(*(tasks[a][2] for a in got)) if got else frozenset()
            t_act = max((so[u].travel(r) for r, u in got.values()), default=0)
            total = sum(so[u].cost(r) for r, u in got.values())
            total += sum(
                v for r, k, c, v in owed if r not in verifiers and (k <= t_act or c not in watched)
            )
            key = (-len(got), total, t_act)
            if best_key is None or key < best_key:
                best_key, best_got = key, got
        return best_got

    @staticmethod
    def _distinct(so, tasks, got, cost):
        # distinct stand-offs: a later task taking a used stand-off moves to its next best
        used: set[tuple] = set()
        for a in sorted(got):
            r, u = got[a]
            if u in used:
                alts = sorted(
                    (cost(so[x], r), x) for x in tasks[a][1] if x not in used and r in so[x].reach
                )
                if not alts:
                    del got[a]
                    continue
                got[a] = (r, alts[0][1])
            used.add(got[a][1])
        return got

    def _initial(self, record: VInput) -> VAnswer:
        robots = {r.id: r for r in record.robots}
        upd = list(record.update)
        job = [r for r in upd if not robots[r].delivered]
        notes: list[str] = []
        split: list[int] = []
        clusters = [q for q in record.clusters if q.impact == 1 and q.unresolved]
        tasks = self._tasks(record, clusters, job, notes, split)
        got = self._match(record, tasks, job)
        picks = [(r, u, frozenset(tasks[a][2])) for a, (r, u) in sorted(got.items())]
        picks += self._complete(record, clusters, picks, job, set(split))
        staffed = {c for _, _, w in picks for c in w}
        for a, (cid, _, w) in enumerate(tasks):
            if a not in got and not w <= staffed:
                notes.append(f"cluster {cid}: no free robot can reach a stand-off for it")
        so = {tuple(s.cell): s for s in record.standoffs}
        out: dict[int, Assignment] = {}
        watched: set[tuple] = set()
        T = 0
        for r, u, w in picks:
            out[r] = Assignment(
                robot=r, role=Role.VERIFY, standoff=u, watch=[list(c) for c in sorted(w)]
            )
            watched.update(w)
            T = max(T, so[u].travel(r))
        for r in upd:
            if r in out:
                continue
            info = robots[r]
            K = info.K
            if info.delivered or K is None or (K > T and tuple(info.trajectory[K]) in watched):
                out[r] = self._plain(r, Role.HOLD)
            else:
                out[r] = self._plain(r, Role.ADAPT)
        return VAnswer(
            assignments=[out[r] for r in upd], notes=notes, split_clusters=sorted(set(split))
        )

    @staticmethod
    def _complete(record: VInput, clusters, picks, job: list[int], split: set[int]):
        """Staff what the matching left open while a free robot can still help: a
        cluster seen whole gets a free robot at an unused stand-off that sees it whole;
        a split cluster's unwatched cells get free robots, most new cells first. (The
        matching keeps stand-offs distinct after the fact and may drop a task.)"""
        so = {tuple(s.cell): s for s in record.standoffs}
        vis = {u: _cells(s.visible) for u, s in so.items()}
        used = {u for _, u, _ in picks} | _cells(record.busy_standoffs) | _cells(record.exclude)
        verif = {r for r, _, _ in picks}
        watched = {c for _, _, w in picks for c in w}
        extra: list[tuple[int, tuple, frozenset[tuple]]] = []  # (robot, stand-off, watch)
        for q in clusters:
            cells = _cells(q.unresolved)
            if any(cells <= w for _, _, w in picks + extra):
                continue
            free = [r for r in job if r not in verif]
            if q.id not in split:
                cand = [
                    (so[u].cost(r), so[u].travel(r), r, u)
                    for u, v in vis.items()
                    if cells <= v and u not in used
                    for r in free
                    if r in so[u].reach
                ]
                if cand:
                    _, _, r, u = min(cand)
                    extra.append((r, u, cells))
                    used.add(u)
                    verif.add(r)
                    watched |= cells
                continue
            while True:
                left = cells - watched
                free = [r for r in job if r not in verif]
                split_cand = [
                    (-len(v & left), so[u].cost(r), so[u].travel(r), r, u)
                    for u, v in vis.items()
                    if u not in used and v & left
                    for r in free
                    if r in so[u].reach
                ]
                if not left or not split_cand:
                    break
                _, _, _, r, u = min(split_cand)
                w = vis[u] & cells
                extra.append((r, u, w))
                used.add(u)
                verif.add(r)
                watched |= w
        return extra

    # -- close event -----------------------------------------------------------------
    def _close(self, record: VInput) -> VAnswer:
        robots = {r.id: r for r in record.robots}
        upd = list(record.update)
        watched_by_others: set[tuple] = set()
        for other in record.robots:
            if other.role == Role.VERIFY and other.id not in upd:
                watched_by_others.update(tuple(c) for c in other.watch)
        blocking = {q for r in record.robots if r.blocked and not r.delivered for q in r.blocked_by}
        mission_done = all(r.delivered for r in record.robots)
        targets = [
            q
            for q in record.clusters
            if q.unresolved
            and (mission_done or q.id in blocking)
            and not _cells(q.unresolved) <= watched_by_others
        ]
        busy = _cells(record.busy_standoffs)
        so = [s for s in record.standoffs if tuple(s.cell) not in busy]
        cost = np.full((len(targets), len(upd)), _BIG)
        # pick[a, b]: the index in so of the stand-off target a's robot b would go to
        pick = np.full((len(targets), len(upd)), -1, dtype=np.int64)
        # once per stand-off, not per (target, robot, stand-off)
        vis = [_cells(s.visible) for s in so]
        # the update's robots as indices 0..m-1 (a robot listed twice has two columns)
        index = {r: k for k, r in enumerate(dict.fromkeys(upd))}
        col = np.array([index[r] for r in upd], dtype=np.int64)
        reach = _ReachArrays(so, index)
        for a, q in enumerate(targets):
            cells = _cells(q.unresolved) - watched_by_others
            # per robot the least (-seen, d, u) over the stand-offs that see the target:
            # the stand-offs in order of u, a robot's entry replaced only by one that
            # sees strictly more or as much from strictly nearer (the first least u)
            sees = sorted(
                (tuple(so[j].cell), n, j) for j, n in enumerate(len(v & cells) for v in vis) if n
            )
            m = len(index)
            seen = np.zeros(m, dtype=np.int64)
            dist = np.full(m, np.inf)
            at = np.full(m, -1, dtype=np.int64)
            for _, n, j in sees:
                ri, d = reach[j]
                s_old, d_old = seen[ri], dist[ri]
                better = (n > s_old) | ((n == s_old) & (d < d_old))
                ri = ri[better]
                seen[ri] = n
                dist[ri] = d[better]
                at[ri] = j
            row = np.where(at >= 0, -seen * 10_000 + dist, _BIG)
            cost[a] = row[col]
            pick[a] = at[col]
        out: dict[int, Assignment] = {}
        used: set[tuple] = set()
        if targets and upd:
            rows, cols = linear_sum_assignment(cost)
            for a, b in sorted(zip(rows, cols, strict=True)):
                if cost[a, b] >= _BIG:
                    continue
                r, u = upd[int(b)], tuple(so[int(pick[a, b])].cell)
                if u in used:
                    continue
                used.add(u)
                s = next(x for x in so if tuple(x.cell) == u)
                w = sorted(_cells(s.visible) & _cells(targets[int(a)].unresolved))
                out[r] = Assignment(
                    robot=r, role=Role.VERIFY, standoff=u, watch=[list(c) for c in w]
                )
        for r in upd:
            if r not in out:
                out[r] = self._plain(r, Role.REST if robots[r].delivered else Role.ADAPT)
        return VAnswer(assignments=[out[r] for r in upd])

    # -- planning failure ------------------------------------------------------------
    def _retry(self, record: VInput) -> VAnswer:
        robots = {r.id: r for r in record.robots}
        out = []
        busy = _cells(record.busy_standoffs) | _cells(record.exclude)
        for r in record.update:
            info = robots[r]
            want = _cells(info.watch) & _cells(c for q in record.clusters for c in q.unresolved)
            best = None
            for s in record.standoffs:
                u = tuple(s.cell)
                if u in busy or r not in s.reach or not want or not want <= _cells(s.visible):
                    continue
                key = (s.reach[r], u)
                if best is None or key < best:
                    best = key
            if info.role == Role.VERIFY and best is not None:
                out.append(
                    Assignment(
                        robot=r,
                        role=Role.VERIFY,
                        standoff=best[1],
                        watch=[list(c) for c in sorted(want)],
                    )
                )
                busy = busy | {best[1]}
            else:
                out.append(
                    Assignment(
                        robot=r,
                        role=Role.REST if info.delivered and record.event == "E3" else Role.ADAPT,
                    )
                )
        return VAnswer(assignments=out)


class _ReachArrays:
    """Each stand-off's reach over a close call's robots, as arrays (robot index, d_i(u)),
    made when first asked: a close record prices every stand-off for most of a large
    fleet, and its targets ask a stand-off's reach once each."""

    def __init__(self, so: list, index: dict[int, int]) -> None:
        self.so = so
        top = max(index, default=-1) + 1
        self.lookup = np.full(top, -1, dtype=np.int64)
        for r, k in index.items():
            if r >= 0:
                self.lookup[r] = k
        self.made: dict[int, tuple] = {}

    def __getitem__(self, j: int) -> tuple:
        got = self.made.get(j)
        if got is None:
            reach = self.so[j].reach
            ids = np.fromiter(reach.keys(), dtype=np.int64, count=len(reach))
            d = np.array(list(reach.values()), dtype=np.float64)  # (a None: nan, dropped)
            ok = (ids >= 0) & (ids < len(self.lookup)) & ~np.isnan(d)
            ri = self.lookup[ids[ok]]
            mine = ri >= 0
            got = self.made[j] = (ri[mine], d[ok][mine])
        return got
