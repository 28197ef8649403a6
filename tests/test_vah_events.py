"""VAH's events E0-E3, each on a crafted claim, with its effect."""

from __future__ import annotations

import numpy as np
import pytest

from vah.claims import clusters
from vah.runner import Injection, RunConfig
from vah.runner.run import claim_state, run_method
from vah.runner.scenario import get_layout, get_scenario
from vah.trace import validate_trace
from vah.world import INF

N, TH = 3, 4


def _run(cells_xy):
    sc = get_scenario(get_layout(None, N), N)
    st = claim_state(sc, TH)
    g = sc.layout.grid
    X = frozenset(g.id(c) for c in cells_xy)
    inj = Injection(TH, X, clusters(g, X, st.trajectory_cells()), {}, 1, {}, {})
    res = run_method(sc, RunConfig(robots=N, seed=1, category="low", method="vah"), inj)
    assert res.status == "ok" and validate_trace(res.trace) == []
    return sc, st, res.trace


def _events(tr, kind):
    return [e for s in tr["steps"] for e in s["events"] if e["type"] == kind]


def _path_cell(st, i, k):
    return st.grid.cell(st.trusted[i].cells[k])


def test_e1_verifier_resolves_and_adapts():
    sc, st, _ = _run([])  # noqa: F841 - warm the scenario
    target = _path_cell(st, 0, 30)
    _, _, tr = _run([target])
    first = tr["verifier_calls"][0]
    roles = {a["robot"]: a["role"] for a in first["answer"]["assignments"]}
    verifier = next(r for r, role in roles.items() if role == "Verify")
    e1 = _events(tr, "E1")
    assert e1 and e1[0]["robots"] == [verifier]
    call = next(c for c in tr["verifier_calls"] if c["event"] == "E1")
    assert call["robots"] == [verifier] and call["answer"]["assignments"][0]["role"] == "Adapt"
    # E1 may only answer Adapt: its record offers no stand-off (the initial call's does)
    assert call["input"]["standoffs"] == [] and first["input"]["standoffs"]
    t = e1[0]["t"]
    assert tr["steps"][t]["unresolved"] == []  # its watch is resolved at that step


def test_e0_incidental_scan_replans_without_a_call():
    sc, st, _ = _run([])
    g = st.grid
    on = st.trajectory_cells()
    # a near-path cell (I(q) = 0): observed in passing, deferred by V
    near = next(
        c
        for c in st.trusted[1].cells[8:]
        for nb in g.neighbours[c]
        if nb not in on and nb not in st.pickups and nb not in st.dropoffs and nb not in st.pos
    )
    cell = next(
        nb
        for nb in g.neighbours[near]
        if nb not in on and nb not in st.pickups and nb not in st.dropoffs
    )
    _, _, tr = _run([g.cell(cell)])
    assert tr["clusters"][0]["impact"] == 0
    first = tr["verifier_calls"][0]["answer"]["assignments"]
    assert all(a["role"] != "Verify" for a in first)  # I(q) = 0 waits for the close event
    e0 = _events(tr, "E0")
    assert e0, "the cell is seen in passing"
    assert [c["t"] for c in tr["verifier_calls"]].count(e0[0]["t"]) == 0  # no call of V


def test_e2_drop_off_makes_a_robot_idle_without_a_call():
    _, st, _ = _run([])
    _, _, tr = _run([_path_cell(st, 2, 25)])
    e2 = _events(tr, "E2")
    assert e2
    for e in e2:
        assert tr["steps"][e["t"]]["roles"][e["robots"][0]] in ("Idle", "Rest", "Verify")
        assert not [c for c in tr["verifier_calls"] if c["t"] == e["t"] and c["event"] == "E2"]


def test_e3_close_sends_an_idle_robot_to_an_offpath_cluster():
    sc, st, _ = _run([])
    g = st.grid
    on = st.trajectory_cells()
    w = g.width
    far = next(
        c
        for c in range(g.size)
        if not g.blocked[c]
        and len(g.neighbours[c]) < 4
        and c not in st.pickups
        and c not in st.dropoffs
        and c not in st.pos
        and all(abs(c % w - p % w) + abs(c // w - p // w) > 5 for p in on)
    )
    _, _, tr = _run([g.cell(far)])
    e3 = _events(tr, "E3")
    assert e3, "X_t is not empty when the last job is delivered"
    t3 = e3[0]["t"]
    assert all(tr["steps"][t3]["delivered"])
    close = next(c for c in tr["verifier_calls"] if c["event"] == "E3")
    # at most one per I(q)=0 cluster
    assert sum(a["role"] == "Verify" for a in close["answer"]["assignments"]) == 1
    assert tr["metrics"]["coverage"] == 1.0 and tr["metrics"]["T_V"] > tr["metrics"]["T_M"]


def test_e3_close_releases_a_sealed_drop_off():
    sc, st, _ = _run([])
    g = st.grid
    seal = [g.cell(nb) for nb in g.neighbours[st.jobs[1].dropoff]]
    _, _, tr = _run(seal)
    assert all(tr["steps"][-1]["delivered"]) and tr["steps"][-1]["unresolved"] == []
    events = {e["type"] for s in tr["steps"] for e in s["events"]}
    assert "E1" in events  # the seal is inspected, then robot 1 delivers


@pytest.mark.parametrize("pricing", ["trusted", "legacy"])
def test_vectorised_prices_equal_via_route(pricing):
    """`Routes.prices` (one array pass per robot, used by the initial call) gives
    exactly `via_route`'s arrival, detour and excess for every (robot, stand-off) pair,
    on the fleet at t_H of several claims, for both pricings."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH, Routes, via_route
    from vah.runner import RunConfig, run
    from vah.verification import standoffs

    pairs = []

    class Check(VAH):
        def begin(self, fleet):
            routes = Routes(fleet)
            xt = fleet.unresolved()
            so = standoffs(
                fleet.grid, fleet.vis, xt, xt, fleet.positions(), fleet.parked(), range(fleet.n)
            )
            # every robot at once, as the initial call prices them (infeasible pairs too)
            robots = list(range(fleet.n))
            cols = sorted(set().union(*(so.feasible(i) for i in robots)))
            dm = np.array(
                [[so.feasible(i).get(u, INF) for u in cols] for i in robots], dtype=np.int64
            )
            rows = routes.price_rows(robots, cols, dm, dm < INF, pricing)
            for i in range(fleet.n):
                feas = so.feasible(i)
                us = list(feas)
                got = routes.prices(i, us, [feas[u] for u in us], pricing)
                for k, u in enumerate(us):
                    a, d, _, x = via_route(fleet, i, u, feas[u], routes, pricing)
                    assert (got[0][k], got[1][k], got[2][k]) == (a, d, x), (i, u)
                    assert tuple(rows[:, i, cols.index(u)]) == (a, d, x), (i, u)
                    pairs.append((i, u))
            super().begin(fleet)

    METHODS.register("vah-prices-check", "test: VAH checking vectorised prices", Check)
    try:
        for cat, seed in (("low", 1), ("high", 9), ("mixed", 4), ("high", 2)):
            res = run(RunConfig(robots=12, category=cat, seed=seed, method="vah-prices-check"))
            assert res.status == "ok"
    finally:
        METHODS._specs.pop("vah-prices-check", None)
    assert len(pairs) > 500


@pytest.mark.parametrize("pricing", ["trusted", "legacy"])
def test_initial_record_prices_every_consequential_pair_as_via_route(pricing):
    """The initial record's ``arrival``, ``detour`` and ``excess`` (`_price_initial`: rows
    priced per robot, read back per stand-off) hold exactly the feasible pairs whose
    stand-off sees a cell of an I(q) = 1 cluster, each with `via_route`'s numbers, and
    list robots in update order."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH, Routes, via_route
    from vah.runner import RunConfig, run

    seen = []

    class Check(VAH):
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)
            self.pricing = pricing

        def begin(self, fleet):
            rec = self.build(fleet, "initial", list(range(fleet.n)))
            g, routes = fleet.grid, Routes(fleet)
            conseq = {tuple(c) for q in rec.clusters if q.impact == 1 for c in q.unresolved}
            for s in rec.standoffs:
                u = g.id(s.cell)
                want = {}
                if conseq & {tuple(c) for c in s.visible}:
                    for i, d in s.reach.items():
                        a, det, _, x = via_route(fleet, i, u, d, routes, self.pricing)
                        want[i] = (a, det, x)
                got = {i: (s.arrival[i], s.detour[i], s.excess[i]) for i in s.arrival}
                assert got == want, s.cell
                assert list(s.arrival) == sorted(s.arrival) == list(s.excess)
                seen.append(len(want))
            super().begin(fleet)

    METHODS.register("vah-initial-check", "test: VAH checking the initial prices", Check)
    try:
        for cat, seed in (("low", 1), ("high", 9), ("mixed", 4)):
            cfg = RunConfig(robots=12, category=cat, seed=seed, method="vah-initial-check")
            assert run(cfg).status == "ok"
    finally:
        METHODS._specs.pop("vah-initial-check", None)
    assert sum(seen) > 100 and 0 in seen  # priced pairs, and stand-offs left unpriced


def test_a_verifier_walled_in_by_parked_robots_counts_as_stuck_a_claim_does_not():
    """`VAH._parked_in`: a verifier whose stand-off robots parked around since V chose it
    goes back to V (after a few steps, like a stale one); one behind unresolved claimed
    cells waits for the claim as before (the Kill category)."""
    from vah.methods.base import IDLE, Belief, Fleet, Purpose, RobotState
    from vah.methods.vah import VAH
    from vah.planning import Trajectory
    from vah.sensing import visibility
    from vah.world import Job, parse_map

    g = parse_map("type octile\nheight 1\nwidth 7\nmap\n.......\n")
    at, mid, u = g.id((0, 0)), g.id((3, 0)), g.id((6, 0))

    def fleet(parked: bool, claimed: bool) -> Fleet:
        robots = [
            RobotState(at, False, False, Trajectory(0, (at,)), targets=(u,), planned_for=(u,)),
            RobotState(mid, True, True, Trajectory(0, (mid,))),
        ]
        robots[0].belief = Belief.UNRESOLVED
        robots[0].purpose = Purpose.STANDOFF
        robots[1].purpose = IDLE if parked else Purpose.WAIT
        f = Fleet(
            grid=g, vis=visibility(g, 1), jobs=(Job(at, u, 0), Job(mid, mid, 0)), t=0, robots=robots
        )
        if claimed:
            f.X, f.Xt = frozenset({mid}), {mid}
        return f

    assert VAH._parked_in(fleet(parked=True, claimed=False), 0)
    assert not VAH._parked_in(fleet(parked=False, claimed=True), 0)
    assert not VAH._parked_in(fleet(parked=False, claimed=False), 0)


def test_a_verifier_stuck_after_its_retries_gives_up_and_the_run_ends(monkeypatch):
    """`VAH._retry_stuck`: a verifier that still cannot reach its stand-off once its
    retries are spent goes on as an Adapt robot (its cells stay unresolved) instead of
    staying active forever (VAH with 1000 robots on the large map ran to the step limit
    with three such verifiers)."""
    import vah.methods.vah as vah_mod
    from vah.runner import RunConfig, run
    from vah.trace import validate_trace

    # every verifier counts as walled in, every step
    monkeypatch.setattr(vah_mod.VAH, "_parked_in", lambda self, fleet, i, parked=None: True)
    res = run(RunConfig(robots=12, seed=0, category="mixed", method="vah"))
    assert res.status == "ok"
    assert res.counters.get("verifier_giveups", 0) >= 1
    assert res.counters.get("verifier_retries", 0) >= vah_mod.MAX_RETRIES
    gave_up = [
        e for s in res.trace["steps"] for e in s["events"] if e["type"] == "verifier_gave_up"
    ]
    assert gave_up and all(isinstance(e["robot"], int) for e in gave_up)
    assert validate_trace(res.trace) == []


# runs whose close calls leave stand-offs out (found by trying the default layout)
CLOSE_RUNS = [
    (None, 12, "mixed", 0),
    (None, 12, "kill", 1),
    (None, 20, "mixed", 2),
    (None, 20, "kill", 0),
]


def test_a_close_record_without_watched_only_standoffs_gets_the_same_answer():
    """A close record offers only the stand-offs that see a cell no active verifier
    watches (`_close_need`); each keeps its visible cells and reach, and the
    deterministic module answers it exactly as it answers the record of every stand-off
    of X_t, at every close call of several runs, some of which leave stand-offs out."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH, build_record
    from vah.runner import RunConfig, run
    from vah.verification import DeterministicVerifier

    seen = {"calls": 0, "narrowed": 0}

    class Check(VAH):
        def call(self, fleet, event, update, exclude=()):
            if event == "E3":
                args = (self.on_path, self.pricing, self.adapt_slack, self.lazy_on_path)
                narrow = build_record(fleet, event, update, exclude, *args)
                full = build_record(fleet, event, update, exclude, *args, narrow_close=False)
                wide = {tuple(s.cell): s for s in full.standoffs}
                # from the record alone: the stand-offs that see an unwatched cell of X_t
                xt = {tuple(c) for c in full.claim} - {tuple(c) for c in full.observed}
                others = [r for r in full.robots if r.role == "Verify" and r.id not in update]
                open_ = xt - {tuple(c) for r in others for c in r.watch}
                want = [
                    u for u, w in wide.items() if not others or open_ & set(map(tuple, w.visible))
                ]
                assert [tuple(s.cell) for s in narrow.standoffs] == want, fleet.t
                for s in narrow.standoffs:
                    w = wide[tuple(s.cell)]
                    assert (s.visible, s.reach) == (w.visible, w.reach)
                v = DeterministicVerifier()
                assert v.assign(narrow) == v.assign(full), fleet.t
                seen["calls"] += 1
                seen["narrowed"] += len(narrow.standoffs) < len(full.standoffs)
            return super().call(fleet, event, update, exclude)

    METHODS.register("vah-close-check", "test: VAH checking narrowed close records", Check)
    try:
        for layout, n, cat, seed in CLOSE_RUNS:
            res = run(
                RunConfig(
                    layout=layout, robots=n, category=cat, seed=seed, method="vah-close-check"
                )
            )
            assert res.status == "ok"
    finally:
        METHODS._specs.pop("vah-close-check", None)
    assert seen["narrowed"] >= 3, seen


def test_blocked_by_lists_the_clusters_whose_removal_restores_a_route(maps_dir):
    """A record's ``blocked_by`` (built one cluster at a time for every cut robot) is,
    for each robot whose job X_t cuts, the clusters q whose cells, freed, restore its
    route, asked robot by robot as the definition reads (else every unresolved cluster)."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH
    from vah.runner import RunConfig, run

    seen = {"cut": 0, "multi": 0}

    class Check(VAH):
        def build(self, fleet, event, update, exclude=()):
            record = super().build(fleet, event, update, exclude)
            xt, pk = fleet.unresolved(), fleet.parked_cells()
            open_q = [q for q in fleet.extra["clusters"] if q.cells & xt]
            for r in record.robots:
                i = r.id
                job = fleet.job_waypoints(i)
                if r.delivered or fleet.reachable(i, job, xt, pk):
                    assert not r.blocked and r.blocked_by == []
                    continue
                want = [q.id for q in open_q if fleet.reachable(i, job, xt - q.cells, pk)]
                assert r.blocked and r.blocked_by == (want or [q.id for q in open_q]), (fleet.t, i)
                seen["cut"] += 1
                seen["multi"] += len(want) > 1
            return record

    METHODS.register("vah-blocked-check", "test: VAH checking blocked_by", Check)
    try:
        # small-map Kill claims cut robots off with several clusters at once
        small = str(maps_dir / "warehouse-10-20-10-2-1.map")
        for layout, n, seed in ((None, 12, 0), (small, 15, 1), (small, 15, 2)):
            cfg = RunConfig(layout=layout, robots=n, category="kill", seed=seed)
            res = run(cfg.model_copy(update={"method": "vah-blocked-check"}))
            assert res.status == "ok"
    finally:
        METHODS._specs.pop("vah-blocked-check", None)
    assert seen["cut"] >= 100 and seen["multi"] >= 50, seen


def test_close_and_retry_records_wall_the_other_verifiers_standoffs(maps_dir):
    """At the close event and at a retry, d_i(u) has the other active verifiers'
    stand-offs as walls besides X_t, the observed real cells and the parked robots (BFS
    from each robot as the oracle): a stand-off in a pocket behind one is not offered
    as reachable (with 1000 robots on the large map the close event kept sending idle
    robots into such pockets, and 20-23 of them gave up)."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH
    from vah.runner import RunConfig, run
    from vah.world import INF

    seen = {"E3": 0, "retry": 0, "pairs": 0, "busy": 0}

    class Check(VAH):
        def build(self, fleet, event, update, exclude=()):
            record = super().build(fleet, event, update, exclude)
            if event not in ("E3", "retry"):
                return record
            g = fleet.grid
            busy = {fleet.robots[j].standoff for j in self.active if j not in update} - {None}
            for i in update:
                parked = {fleet.robots[j].pos for j in fleet.parked()} - {fleet.robots[i].pos}
                walls = frozenset(fleet.unresolved() | fleet.known_real | parked)
                d = g.distances(fleet.robots[i].pos, walls | busy)
                for s in record.standoffs:
                    u = g.id(tuple(s.cell))
                    assert s.reach.get(i) == (d[u] if d[u] < INF else None), (fleet.t, i, u)
                    seen["pairs"] += 1
            seen[event] += 1
            seen["busy"] += bool(busy)
            return record

    METHODS.register("vah-held-check", "test: VAH checking close and retry records", Check)
    try:
        layout = str(maps_dir / "warehouse-10-20-10-2-1.map")
        cfg = RunConfig(layout=layout, robots=100, category="kill", seed=2)
        assert run(cfg.model_copy(update={"method": "vah-held-check"})).status == "ok"
    finally:
        METHODS._specs.pop("vah-held-check", None)
    # (no pocket is walled in here; the busy stand-offs themselves are the walls checked)
    assert seen["E3"] >= 5 and seen["retry"] >= 1 and seen["busy"] >= 5, seen


def test_a_robot_with_no_job_left_rests_off_the_stations_jobs_still_need(maps_dir):
    """An idle robot the close event sent out whose watch is resolved on another robot's
    drop-off does not park there for good (that job could never be delivered: this run
    went to the step limit): it rests on the nearest cell that no job still needs, and
    every job is delivered."""
    from vah.runner import RunConfig, run

    layout = str(maps_dir / "warehouse-10-20-10-2-1.map")
    res = run(RunConfig(layout=layout, robots=50, category="kill", seed=7, method="vah"))
    assert res.status == "ok" and validate_trace(res.trace) == []
    tr = res.trace
    aside = _events(tr, "rest_aside")
    assert aside, "the run sends no robot aside"
    done = {e["robot"]: e["t"] for e in _events(tr, "delivered")}
    assert len(done) == 50
    for e in aside:
        i, cell, t = e["robot"], tuple(e["cell"]), e["t"]
        assert done[i] <= t  # only a robot with no job left rests
        # no robot still to deliver then has the cell as its drop-off
        assert all(tuple(tr["dropoffs"][j]) != cell for j, tj in done.items() if tj > t)
        # it ends there: its last planned cell in the trace
        last = [s["plans"][str(i)] for s in tr["steps"] if str(i) in s.get("plans", {})]
        assert last and tuple(last[-1][-1]) == cell


def test_moves_left_is_the_suffix_moves_in_a_run(monkeypatch):
    """`Fleet.moves_left` (running move counts, one per plan) answers what
    ``plan.suffix(t).moves()`` does, at every call of a local-replans run (where
    `VAH._concerned`'s Python loop asks it of every mover at each scan; the compiled
    one, `_dump.screen`, counts them itself and is tested in test_scale.py)."""
    import vah.methods.vah as vah_mod
    from vah.methods.base import Fleet
    from vah.runner import run

    monkeypatch.setattr(vah_mod, "_dump", None)

    asked = []
    real = Fleet.moves_left

    def checked(self, i):
        got = real(self, i)
        assert got == self.robots[i].plan.suffix(self.t).moves()
        plan = self.robots[i].plan
        asked.append((self.t - plan.t0) / len(plan.cells))
        t = self.t
        try:  # the same plan (its memo) before it starts and once it has ended
            for self.t in (plan.t0 - 2, plan.t0, plan.end, plan.end + 3):
                assert real(self, i) == plan.suffix(self.t).moves()
        finally:
            self.t = t
        return got

    monkeypatch.setattr(Fleet, "moves_left", checked)
    res = run(RunConfig(robots=20, seed=4, category="mixed", method="vah", replans="local"))
    assert res.status == "ok"
    assert len(asked) > 50 and 0 < max(asked) < 1  # movers: inside their plans


@pytest.mark.parametrize(
    ("layout", "n", "cat", "seed"),
    [(None, 20, "mixed", 2), ("warehouse-10-20-10-2-1.map", 60, "kill", 1)],
)
def test_a_record_from_the_robots_fast_path_equals_a_fresh_one(maps_dir, layout, n, cat, seed):
    """`build_record` reuses a robot's entry and trajectory JSON when its plan, X_t, k and
    state are those it was last made of: at every call of two runs the record (and its
    digest) equals one built with that memo emptied, and the fast path is taken."""
    from vah.methods import METHODS
    from vah.methods.vah import VAH, _input_entry
    from vah.runner import RunConfig, run

    seen = {"calls": 0, "held": 0}

    class Check(VAH):
        def build(self, fleet, event, update, exclude=()):
            memo = fleet._record_memo
            seen["held"] += len(memo.get("robot_fast", {}))  # entries the fast path may take
            rec = super().build(fleet, event, update, exclude)
            digest = _input_entry(fleet, rec)
            memo["robot_fast"] = {}
            fresh = super().build(fleet, event, update, exclude)
            assert fresh == rec, (event, fleet.t)
            assert _input_entry(fleet, fresh) == digest, (event, fleet.t)
            seen["calls"] += 1
            return rec

    METHODS.register("vah-fast-check", "test: VAH checking the record's fast path", Check)
    try:
        path = str(maps_dir / layout) if layout else None
        res = run(
            RunConfig(layout=path, robots=n, category=cat, seed=seed, method="vah-fast-check")
        )
        assert res.status == "ok"
    finally:
        METHODS._specs.pop("vah-fast-check", None)
    assert seen["calls"] >= 3 and seen["held"] >= n, seen
