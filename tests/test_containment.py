"""VAH contains the cascade: the excess objective, on-path verification, replans that
never make a safe robot worse, late detours, and a module that never breaks its rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.claims import clusters
from vah.errors import ClaimError, OperatorError
from vah.methods.base import Belief, Fleet, RobotState
from vah.methods.vah import build_record
from vah.planning import ReservationTable, Trajectory, keep_prefix, plan_path
from vah.runner import Injection, RunConfig, run
from vah.runner.run import add_excess, claim_state, inject, rng_for, run_method, run_methods
from vah.runner.scenario import get_layout, get_scenario, new_fleet
from vah.sim import scan
from vah.trace import validate_trace
from vah.trace.io import dumps
from vah.verification import VERIFIERS, validate
from vah.verification.roles import Role
from vah.world import parse_map

N, TH = 3, 4


def _crafted(cells_xy, n=N, th=TH, **kw):
    sc = get_scenario(get_layout(None, n), n)
    stt = claim_state(sc, th)
    g = sc.layout.grid
    X = frozenset(g.id(c) for c in cells_xy)
    inj = Injection(th, X, clusters(g, X, stt.trajectory_cells()), {}, 1, {}, {})
    res = run_method(sc, RunConfig(robots=n, seed=1, category="low", method="vah"), inj, **kw)
    assert res.status == "ok" and validate_trace(res.trace) == []
    return sc, stt, res


def test_a_robot_verifying_its_own_cell_on_its_way_has_zero_excess():
    sc, stt, _ = _crafted([])
    g = stt.grid
    # a cell deep on robot 0's trusted path, on nobody else's: it sees it two cells ahead
    others = set().union(*(set(stt.trusted[j].cells) for j in range(1, N)))
    cell = next(
        c
        for c in stt.trusted[0].cells[20:]
        if c not in others and c not in stt.pickups and c not in stt.dropoffs
    )
    _, _, res = _crafted([g.cell(cell)])
    tr = res.trace
    call = tr["verifier_calls"][0]
    roles = {a["robot"]: a for a in call["answer"]["assignments"]}
    assert roles[0]["role"] == "Verify"
    so = next(s for s in call["input"]["standoffs"] if s["cell"] == roles[0]["standoff"])
    assert "0" in so["on_path"] or 0 in so["on_path"]
    nominal = [t.suffix(TH).moves() for t in sc.nominal]
    moves = res.metrics["moves"]
    assert moves[0] == nominal[0]  # the verifier kept its trusted trajectory
    assert sum(max(0, a - b) for a, b in zip(moves, nominal, strict=True)) == 0


def test_a_robot_that_meets_another_cluster_first_still_verifies_its_own_on_its_way():
    n = 6
    sc, stt, _ = _crafted([], n=n)
    g = stt.grid
    a, b = g.id((37, 3)), g.id((37, 11))
    paths = [stt.trusted[j].cells[TH:] for j in range(n)]
    # the crafted case: A on robots 1 and 3's trusted paths, B later on robot 1's only
    assert a in paths[1] and a in paths[3] and b in paths[1]
    assert paths[1].index(a) < paths[1].index(b) and all(
        b not in paths[j] for j in range(n) if j != 1
    )
    nominal = [t.suffix(TH).moves() for t in sc.nominal]

    def excess(res):
        return sum(max(0, x - y) for x, y in zip(res.metrics["moves"], nominal, strict=True))

    # lazily: robot 1 keeps its trusted path past A (it sees A first) and verifies B on its way
    _, _, res = _crafted([(37, 3), (37, 11)], n=n)
    roles = {x["robot"]: x for x in res.trace["verifier_calls"][0]["answer"]["assignments"]}
    assert roles[1]["role"] == "Verify" and g.id(tuple(roles[1]["standoff"])) in paths[1]
    assert excess(res) == 0
    # the strict reading (no lazy execution) pays for it
    from vah.verification import DeterministicVerifier

    _, _, strict = _crafted(
        [(37, 3), (37, 11)], n=n, adapt_slack=0, verifier=DeterministicVerifier(lazy=False)
    )
    assert excess(strict) > 0


def test_replan_never_adds_moves_to_a_safe_robot():
    g = parse_map("type octile\nheight 3\nwidth 7\nmap\n.......\n.@@@@@.\n.......\n")
    from vah.sensing import visibility

    vis = visibility(g, 2)
    from vah.world import Job

    start, goal = g.id((0, 0)), g.id((6, 0))
    # a safe trajectory with 6 moves that arrives late (waits first), and a faster one
    slow = Trajectory(0, (start,) * 3 + tuple(g.id((x, 0)) for x in range(1, 7)))
    f = Fleet(
        grid=g,
        vis=vis,
        jobs=(Job(start, goal, 0),),
        t=0,
        robots=[RobotState(start, True, False, slow, targets=(goal,), planned_for=(goal,))],
    )
    f.robots[0].belief = Belief.UNRESOLVED
    before = f.robots[0].plan.moves()
    f.plan([0])
    assert f.robots[0].plan.moves() <= before
    assert f.robots[0].plan == slow  # same moves, earlier arrival: kept (nothing to gain in moves)
    # a detour with more moves than a safe plan is never taken
    detour = Trajectory(
        0,
        tuple(
            g.id(c)
            for c in [
                (0, 0),
                (0, 1),
                (0, 2),
                (1, 2),
                (2, 2),
                (3, 2),
                (4, 2),
                (5, 2),
                (6, 2),
                (6, 1),
                (6, 0),
            ]
        ),
    )
    f.robots[0].plan = detour
    f.plan([0])
    assert f.robots[0].plan.moves() == 6  # fewer moves and no later: replaced


@pytest.mark.parametrize(
    "args", [(12, 636803, "high"), (9, 322699, "high"), (12, 855418, "high"), (12, 615020, "mixed")]
)
def test_scenarios_that_once_broke_the_module_run_to_the_end(args):
    n, seed, cat = args
    _, (res,) = run_methods(RunConfig(robots=n, seed=seed, category=cat, method="vah"), ["vah"])
    assert res.status == "ok"
    assert validate_trace(res.trace) == []
    assert all(c["valid"] for c in res.trace["verifier_calls"])


def test_a_retry_may_reroute_an_idle_close_verifier():
    # every claimed cell real: an idle robot the close event sent cannot be planned, goes
    # back to V ("retry") and gets another stand-off; that re-route is not a new dispatch
    cfg = RunConfig(
        robots=12, seed=3411292449388639528, category="high", method="vah", true_fraction=1.0
    )
    _, (res,) = run_methods(cfg, ["vah"])
    assert res.status == "ok", res.error
    assert any(c["event"] == "retry" for c in res.trace["verifier_calls"])
    assert validate_trace(res.trace) == []
    assert all(c["valid"] for c in res.trace["verifier_calls"])
    assert res.status == "ok"
    assert validate_trace(res.trace) == []
    assert all(c["valid"] for c in res.trace["verifier_calls"])


def _fleet_at_t_H(seed: int, n: int, cat: str) -> Fleet | None:
    """The fleet at t_H after the scan there, as VAH's initial call sees it (None when
    the seed draws no admissible claim)."""
    cfg = RunConfig(robots=n, seed=seed, category=cat, method="vah")
    sc = get_scenario(get_layout(None, n), n)
    try:
        inj = inject(sc, cfg)
    except (ClaimError, OperatorError):
        return None
    f = new_fleet(sc, inj.t_H, rng_for(seed, 3))
    f.t_H, f.X, f.Xt = inj.t_H, inj.claim, set(inj.claim)
    f.trusted = [r.plan for r in f.robots]
    f.extra["clusters"] = inj.clusters
    scan(f)
    return f


def test_scan_sees_what_every_robot_view_sees():
    """`scan` looks only at robots on cells that see a cell of X_t (found once per X_t):
    S_t is still the union of every robot's view met with X_t, as X_t shrinks and
    robots move."""
    done = 0
    for seed in range(40, 52):
        f = _fleet_at_t_H(seed, 10, "mixed")
        if f is None or not f.Xt:
            continue
        rng = np.random.default_rng(seed)
        free = [c for c in range(f.grid.size) if not f.grid.blocked[c]]
        near = sorted({p for c in f.Xt for p in f.vis.seen_by[c]})
        for k in range(6):
            if k == 3:  # a new claim: X_t grows (as `vah.sim.engine` injects one)
                f.Xt |= {int(c) for c in rng.choice(free, 30)}
                f._xt_frozen = None
                near = sorted({p for c in f.Xt for p in f.vis.seen_by[c]})
            for r in f.robots:  # half of them where they see a claimed cell
                r.pos = int(rng.choice(near if rng.random() < 0.5 else free))
            xt = set(f.Xt)
            want = set().union(*(f.vis.seen_sets[r.pos] & xt for r in f.robots))
            assert scan(f) == want and f.Xt == xt - want
            done += bool(want)
    assert done >= 5


def _records(seeds, cats=("low", "high", "mixed", "kill")):
    for seed in seeds:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(2, 13))
        cat = cats[int(rng.integers(len(cats)))]
        f = _fleet_at_t_H(seed, n, cat)
        if f is not None:
            yield build_record(f, "initial", list(range(n)))


def test_lazy_adapt_fields_of_the_record():
    # with rho = 2 every robot sees its first unresolved cell before it reaches it, and an
    # unbounded slack lets a detour start no earlier than the shortest one does
    from vah.methods.vah import LAZY

    seen = 0
    for seed in range(3000, 3012):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 10))
        f = _fleet_at_t_H(seed, n, "high")
        if f is None:
            continue
        strict = build_record(f, "initial", list(range(n)), slack=0)
        lazy = build_record(f, "initial", list(range(n)), slack=LAZY)
        for a, b in zip(strict.robots, lazy.robots, strict=True):
            if a.K is None or a.K == 0 or a.adapt_cost is None:
                continue
            seen += 1
            assert a.sees_first is not None and a.sees_first < a.K
            assert (
                a.detour_by is not None
                and b.detour_by is not None
                and a.detour_by <= b.detour_by < a.K
            )
    assert seen >= 10


def test_every_module_obeys_its_validator_on_random_scenarios():
    mods = {
        name: VERIFIERS.make(name)
        for name in ("deterministic", "deterministic-min-time", "deterministic-detour")
    }
    seen = 0
    for rec in _records(range(1000, 1060)):
        seen += 1
        for name, mod in mods.items():
            ans = mod.assign(rec)
            assert validate(rec, ans) == [], (name, rec.t)
    assert seen >= 40


def _estimate(rec, ans) -> int:
    """The module's objective: verifiers' excess plus the Adapt cost of every other robot
    (0 for a lazy Adapt that sees its first unresolved cell before its detour must start)."""
    so = {tuple(s.cell): s for s in rec.standoffs}
    robots = {r.id: r for r in rec.robots}
    total = 0
    for a in ans.assignments:
        r = robots[a.robot]
        if a.role == Role.VERIFY:
            total += so[tuple(a.standoff)].cost(a.robot)
        elif a.role == Role.ADAPT and not r.delivered:
            lazy_free = (
                r.sees_first is not None and r.detour_by is not None and r.sees_first <= r.detour_by
            )
            total += 0 if lazy_free else (r.adapt_cost or 0)
    return total


def test_excess_module_never_prices_above_the_time_first_module():
    ex, mt = VERIFIERS.make("deterministic"), VERIFIERS.make("deterministic-min-time")
    better = 0
    for rec in _records(range(2000, 2040), cats=("low", "mixed")):
        a, b = ex.assign(rec), mt.assign(rec)
        va = sum(1 for x in a.assignments if x.role == "Verify")
        vb = sum(1 for x in b.assignments if x.role == "Verify")
        if va < vb:  # it staffs at least as many clusters
            continue
        assert _estimate(rec, a) <= _estimate(rec, b)
        better += _estimate(rec, a) < _estimate(rec, b)
    assert better > 0


def _random_grid(rng: np.random.Generator, share: float, w: int = 9, h: int = 7):
    """A w x h MovingAI grid whose cells are blocked with probability ``share`` (one
    ``rng.random`` draw per cell, row by row)."""
    blocked = rng.random(w * h) < share
    return parse_map(
        f"type octile\nheight {h}\nwidth {w}\nmap\n"
        + "\n".join("".join("@" if blocked[y * w + x] else "." for x in range(w)) for y in range(h))
        + "\n"
    )


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_keep_prefix_is_a_tie_break_only(seed):
    rng = np.random.default_rng(seed)
    g = _random_grid(rng, 0.18)
    free = g.free_ids()
    if len(free) < 6:
        return
    a, b, c = (int(x) for x in rng.choice(free, 3, replace=False))
    table = ReservationTable(g.size)
    other = plan_path(g, c, 0, (a,), ReservationTable(g.size))
    if other is not None:
        table.reserve(other, hold=False)
    walls = frozenset(int(x) for x in rng.choice(free, 2, replace=False)) - {a, b}
    best = plan_path(g, a, 0, (b,), table, walls)
    ref = plan_path(g, a, 0, (b,), ReservationTable(g.size))
    if best is None or ref is None:
        return
    out = keep_prefix(g, ref.cells, 0, (b,), table, walls, best)
    assert out.end == best.end and out.moves() == best.moves()
    assert out.cells[0] == a and out.cells[-1] == b
    for k in range(1, len(out.cells)):
        x, y = out.cells[k - 1], out.cells[k]
        assert y == x or y in g.neighbours[x]
        assert y not in walls and table.vertex_free(y, k)
        if x != y:
            assert table.move_free(x, y, k - 1)

    # it shares at least as long a prefix with the reference as the planner's own answer
    def shared(tr):
        k = 0
        while k + 1 < min(len(tr.cells), len(ref.cells)) and tr.cells[k + 1] == ref.cells[k + 1]:
            k += 1
        return k

    assert shared(out) >= shared(best)
    # with slack (lazy Adapt): never worse than best by more than the slack, still valid,
    # and it keeps at least as long a prefix as without slack
    lazy = keep_prefix(g, ref.cells, 0, (b,), table, walls, best, slack=3)
    assert lazy.end <= best.end + 3 and lazy.moves() <= best.moves() + 3
    assert lazy.cells[0] == a and lazy.cells[-1] == b
    for k in range(1, len(lazy.cells)):
        x, y = lazy.cells[k - 1], lazy.cells[k]
        assert (y == x or y in g.neighbours[x]) and y not in walls and table.vertex_free(y, k)
    assert shared(lazy) >= shared(out)


def test_two_cell_aisle_layout_has_the_same_stations():
    a, b = get_layout(None, 12), get_layout("warehouse-48x28-wide", 12)
    assert (a.grid.width, a.grid.height) == (b.grid.width, b.grid.height) == (48, 28)
    assert a.pickups == b.pickups and a.dropoffs == b.dropoffs and a.starts == b.starts
    # every shelf aisle is two cells wide: no free cell between two blocked ones in a row
    g = b.grid
    row = [g.blocked[g.id((x, 5))] for x in range(5, 43)]
    assert not any(row[i - 1] and not row[i] and row[i + 1] for i in range(1, len(row) - 1))
    _, (res,) = run_methods(
        RunConfig(robots=6, seed=3, category="high", method="vah", layout="warehouse-48x28-wide"),
        ["vah"],
    )
    assert res.status == "ok" and validate_trace(res.trace) == []


@pytest.mark.parametrize("name", [n for n in VERIFIERS.names() if not n.startswith("llm")])
def test_every_verification_module_is_deterministic_and_valid(name):
    # a -plus module follows vah-plus's rules
    method = "vah-plus" if name.endswith("-plus") else "vah"
    cfg = RunConfig(robots=9, seed=5, category="high", method=method, verifier=name)
    a, b = run(cfg), run(cfg)
    assert dumps(a.trace) == dumps(b.trace)
    assert a.status == "ok" and validate_trace(a.trace) == []
    assert all(c["valid"] for c in a.trace["verifier_calls"])
    assert {c["module"] for c in a.trace["verifier_calls"]} == {name}


def test_standoff_distances_rooted_at_standoffs_equal_rooted_at_robots():
    from vah.sensing import visibility
    from vah.verification import standoffs

    g = get_layout(None, 12).grid
    vis = visibility(g, 2)
    rng = np.random.default_rng(3)
    free = g.free_ids()
    for _ in range(20):
        cells = [int(x) for x in rng.choice(free, 40, replace=False)]
        X = frozenset(cells[:1])
        pos = cells[6:40]
        parked = list(range(0, 34, 3))
        many = standoffs(g, vis, X, X, pos, parked, range(34))  # 34 robots: rooted at stand-offs
        for i in range(34):
            few = standoffs(g, vis, X, X, pos, parked, [i])  # one robot: rooted at the robot
            assert many.dist[i] == few.dist[i]
        assert len(many.visible) < 34  # the stand-off-rooted branch was taken


def _aisle():
    # a one-cell aisle (x = 2, y = 1..3) between two shelves, open rows above and below
    g = parse_map("type octile\nheight 5\nwidth 5\nmap\n.....\n.@.@.\n.@.@.\n.@.@.\n.....\n")
    ref = tuple(g.id((2, y)) for y in range(5))  # straight down the aisle
    walls = frozenset({g.id((2, 3))})  # a claimed cell in the aisle
    # a follower two steps behind on the same trusted way
    follower = Trajectory(
        0, (g.id((1, 0)), g.id((1, 0)), g.id((2, 0)), g.id((2, 1)), g.id((2, 2)), g.id((2, 2)))
    )
    return g, ref, walls, follower


def test_free_along_matches_the_table():
    g, ref, walls, follower = _aisle()
    table = ReservationTable(g.size)
    assert table.free_along(Trajectory(0, ref))
    table.reserve(follower)
    # turns back into the follower at t = 3
    assert not table.free_along(Trajectory(0, ref[:3] + ref[1:2]))
    # ahead of it, but cannot hold (2, 2) for good
    assert not table.free_along(Trajectory(0, ref[:3]))
    assert table.free_along(Trajectory(0, ref))  # ahead of it all the way down


@pytest.mark.parametrize("ghost", [False, True])
def test_a_follower_shortens_a_lazy_prefix_unless_the_detour_is_planned_on_the_static_map(ghost):
    g, ref, walls, follower = _aisle()
    goal = (g.id((2, 4)),)
    table = ReservationTable(g.size)
    table.reserve(follower)
    best = plan_path(g, ref[0], 0, goal, table, walls)
    assert best is not None
    tr = keep_prefix(g, ref, 0, goal, table, walls, best, slack=10**6, ghost=ghost)
    assert not walls & set(tr.cells)  # never through the claimed cell
    shared = next(k for k in range(len(tr.cells)) if k == len(ref) or tr.cells[k] != ref[k])
    empty = keep_prefix(
        g,
        ref,
        0,
        goal,
        ReservationTable(g.size),
        walls,
        plan_path(g, ref[0], 0, goal, ReservationTable(g.size), walls),
        slack=10**6,
    )
    deepest = next(k for k in range(len(empty.cells)) if empty.cells[k] != ref[k])
    assert deepest == 3  # alone, it walks to (2, 2), next to the cell, before it must turn back
    # the follower (reserved) blocks the way back: without ghost the detour starts at the top
    assert shared == (3 if ghost else 1)
    if ghost:  # its probes ran against the shared empty table, and left it empty
        from vah.planning.prefer import _empty

        assert _empty(g.size) is _empty(g.size)
        assert _empty(g.size).state() == ReservationTable(g.size).state()


def _high9_rep1_extra(robot: int, **kw) -> int:
    """Robot's extra moves over Nominal in High, N = 9, repetition 1 of the paper grid, run
    by VAH with ``kw`` (a valid trace checked)."""
    sc = get_scenario(get_layout(None, 9), 9)
    cfg = RunConfig(robots=9, seed=1405880135210571852, category="high", method="vah")
    inj = inject(sc, cfg)
    res = run_method(sc, cfg, inj, **kw)
    add_excess(res, sc, inj)
    assert res.status == "ok" and validate_trace(res.trace) == []
    return res.metrics["moves"][robot] - res.trace["nominal_moves"][robot]


def test_an_on_path_verifier_followed_down_an_aisle_keeps_its_trusted_trajectory():
    # High, N = 9, repetition 1 of the paper grid: robot 2 verifies on its way down the
    # aisle x = 10 past (10, 12), robot 4 two steps behind it on its own trusted way
    assert _high9_rep1_extra(2, ghost=True) == 0
    assert _high9_rep1_extra(2, ghost=False) > 0


def test_a_lazy_robot_follows_its_trusted_trajectory_again_once_its_cells_are_seen():
    # same repetition: robot 1 verifies (37, 7) from (37, 8) on its way down x = 37, past
    # (37, 3), which it sees at t_H + 1; its first plan had to turn at (37, 2)
    assert _high9_rep1_extra(1, lazy_replan=True) == 0
    assert _high9_rep1_extra(1, lazy_replan=False) > 0


def test_a_robot_that_missed_its_pickup_is_not_on_its_trusted_trajectory():
    sc = get_scenario(get_layout(None, N), N)
    fleet = new_fleet(sc)
    fleet.trusted = list(sc.nominal)
    i = 0
    tr = fleet.trusted[i]
    k = tr.cells.index(fleet.jobs[i].pickup)
    after = next(j for j in range(k + 1, len(tr.cells)) if tr.cells[j] != fleet.jobs[i].pickup)
    fleet.t, fleet.robots[i].pos = after, tr.cells[after]
    fleet.robots[i].carrying = True
    assert fleet.on_trusted(i)
    fleet.robots[i].carrying = False  # where gamma_i is after its pickup, without the resource
    assert not fleet.on_trusted(i)
    fleet.t, fleet.robots[i].pos = 0, tr.cells[0]
    assert fleet.on_trusted(i)


@pytest.mark.parametrize(
    "args", [(12, 1, "high"), (12, 1, "low"), (20, 2, "mixed"), (20, 3, "high")]
)
def test_a_lazy_replan_known_to_be_kept_skips_keep_prefix_and_changes_nothing(args, monkeypatch):
    # `_one_at_a_time` keeps a lazy robot's trajectory without keep_prefix's probes when
    # it follows gamma_i up to gamma_i's first wall: the same trace as with the probes
    import vah.methods.base as base

    n, seed, cat = args
    calls = [0]
    probe = base.keep_prefix

    def counted(*a, **k):
        calls[0] += 1
        return probe(*a, **k)

    monkeypatch.setattr(base, "keep_prefix", counted)
    out = []
    for shortcut in (True, False):
        if not shortcut:  # no prefix reaches past len(ref): the probes always run
            monkeypatch.setattr(base, "_first_wall", lambda ref, walls, blocked: len(ref) + 1)
        calls[0] = 0
        _, (res,) = run_methods(RunConfig(robots=n, seed=seed, category=cat, method="vah"), ["vah"])
        assert res.status == "ok" and validate_trace(res.trace) == []
        out.append((calls[0], dumps(res.trace)))
    assert out[0][1] == out[1][1]
    assert out[0][0] < out[1][0]


def test_first_wall_is_the_first_walled_or_blocked_cell_after_the_start():
    from vah.methods.base import _first_wall

    blocked = [0, 0, 1, 0, 0, 0]
    assert _first_wall((3, 4, 5), frozenset(), blocked) == 3
    assert _first_wall((3, 4, 2, 5), frozenset(), blocked) == 2
    assert _first_wall((5, 4, 3), frozenset({4}), blocked) == 1
    assert _first_wall((4, 3), frozenset({4}), blocked) == 2  # the start is never counted


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 10_000), ghost=st.booleans())
def test_keep_prefix_bounds_with_held_cells_change_no_answer(seed, ghost):
    # keep_prefix screens its probes with distances that also wall the cells held for
    # good at t0 (the maps of best's own search): the same answers as with the walls alone
    import vah.planning.prefer as prefer

    rng = np.random.default_rng(seed)
    g = _random_grid(rng, 0.15)
    free = g.free_ids()
    if len(free) < 8:
        return
    a, b, *parks = (int(x) for x in rng.choice(free, 2 + int(rng.integers(1, 7)), replace=False))
    table = ReservationTable(g.size)
    for p in parks:  # robots parked for good from t = 0
        table.reserve(Trajectory(0, (p,)))
    walls = frozenset(int(x) for x in rng.choice(free, 2, replace=False)) - {a, b}
    ref = plan_path(g, a, 0, (b,), ReservationTable(g.size))
    best = plan_path(g, a, 0, (b,), table, walls)
    if best is None or ref is None:
        return
    got = [
        keep_prefix(g, ref.cells, 0, (b,), table, walls, best, s, ghost=ghost) for s in (0, 2, 9)
    ]
    real = prefer._union
    try:
        prefer._union = lambda walls, parked: walls  # the bound of the walls alone
        want = [
            keep_prefix(g, ref.cells, 0, (b,), table, walls, best, s, ghost=ghost)
            for s in (0, 2, 9)
        ]
    finally:
        prefer._union = real
    assert got == want
