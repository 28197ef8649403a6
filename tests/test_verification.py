"""Stand-offs, the greedy cover, the validator (one answer per violation) and V."""

from __future__ import annotations

import pytest

from vah.methods.vah import build_record
from vah.runner import RunConfig
from vah.runner.run import inject, rng_for
from vah.runner.scenario import get_layout, get_scenario, new_fleet
from vah.sensing import visibility
from vah.sim import scan
from vah.verification import (
    Assignment,
    DeterministicVerifier,
    VAnswer,
    greedy_cover,
    standoffs,
    validate,
)
from vah.verification.standoffs import Standoffs
from vah.world import parse_map


def test_greedy_cover_known_answer_and_ties():
    # two robots, stand-offs a (sees 1, 2), b (sees 2, 3), c (sees 3)
    so = Standoffs(
        {10: frozenset({1, 2}), 11: frozenset({2, 3}), 12: frozenset({3})},
        {0: {10: 5, 11: 2, 12: 1}, 1: {10: 5, 11: 2, 12: 1}},
    )
    picks = greedy_cover(so, {1, 2, 3}, [0, 1])
    # gain 2 ties between 10 and 11; 11 is nearer; robots tie at distance 2: lower index first
    assert picks[0] == (0, 11, frozenset({2, 3}))
    assert picks[1] == (1, 10, frozenset({1}))


def test_standoffs_respect_walls_and_parked():
    g = parse_map("type octile\nheight 3\nwidth 5\nmap\n.....\n.@@@.\n.....\n")
    vis = visibility(g, 2)
    U = {g.id((2, 0))}
    so = standoffs(g, vis, U, frozenset(U), [g.id((0, 2))], [], [0])
    assert g.id((2, 0)) not in so.visible  # the claimed cell is no stand-off
    assert all(u in so.dist[0] for u in so.visible)  # all reachable around the shelf
    assert so.dist[0][g.id((0, 0))] == 2


def test_held_standoffs_are_walls_for_the_distances_only():
    """``held`` (a retry's other verifiers' stand-offs) walls in a dead-end pocket: the
    stand-off behind a held one is infeasible, the held one itself too; without
    ``held`` both are reachable. The candidate list is the same either way."""
    g = parse_map("type octile\nheight 4\nwidth 7\nmap\n.......\n@@@.@@@\n@@@.@@@\n@@@.@@@\n")
    vis = visibility(g, 2)
    U = {g.id((3, 3))}
    pos = [g.id((0, 0))]
    free = standoffs(g, vis, U, frozenset(U), pos, [], [0])
    held = standoffs(g, vis, U, frozenset(U), pos, [], [0], held=frozenset({g.id((3, 1))}))
    assert free.visible == held.visible and {g.id((3, 1)), g.id((3, 2))} <= set(held.visible)
    assert free.dist[0][g.id((3, 2))] == 5 and free.dist[0][g.id((3, 1))] == 4
    assert g.id((3, 2)) not in held.dist[0] and g.id((3, 1)) not in held.dist[0]


@pytest.fixture(scope="module")
def initial():
    cfg = RunConfig(robots=12, seed=2, category="mixed", method="vah")
    sc = get_scenario(get_layout(None, 12), 12)
    inj = inject(sc, cfg)
    f = new_fleet(sc, inj.t_H, rng_for(2, 3))
    f.t_H, f.X, f.Xt, f.trusted = inj.t_H, inj.claim, set(inj.claim), [r.plan for r in f.robots]
    f.extra["clusters"] = inj.clusters
    scan(f)
    rec = build_record(f, "initial", list(range(12)))
    return rec, DeterministicVerifier().assign(rec)


def _codes(rec, ans):
    return {v.code for v in validate(rec, ans)}


def test_deterministic_answer_is_valid_and_json(initial):
    rec, ans = initial
    assert validate(rec, ans) == []
    assert '"update":[0,1,2,3,4,5,6,7,8,9,10,11]' in rec.to_json()
    assert any(a.role == "Verify" for a in ans.assignments)


def _swap(ans, robot, **kw):
    out = [a.model_copy(update=kw) if a.robot == robot else a for a in ans.assignments]
    return VAnswer(assignments=out, notes=ans.notes, split_clusters=ans.split_clusters)


def test_validator_rejects_each_kind(initial):
    rec, ans = initial
    ver = [a for a in ans.assignments if a.role == "Verify"]
    other = [a for a in ans.assignments if a.role != "Verify"]
    v0 = ver[0]
    assert "unknown_robot" in _codes(
        rec, VAnswer(assignments=[*ans.assignments, Assignment(robot=99, role="Hold")])
    )
    assert "missing_robot" in _codes(rec, VAnswer(assignments=ans.assignments[1:]))
    assert "rest_outside_close" in _codes(
        rec, _swap(ans, ans.assignments[0].robot, role="Rest", standoff=None, watch=[])
    )
    if len(ver) > 1:
        assert "duplicate_standoff" in _codes(
            rec, _swap(ans, ver[1].robot, standoff=v0.standoff, watch=v0.watch)
        )
    assert "unknown_standoff" in _codes(rec, _swap(ans, v0.robot, standoff=(0, 0)))
    far = [s for s in rec.standoffs if v0.robot not in s.reach]
    if far:
        assert "unreachable_standoff" in _codes(rec, _swap(ans, v0.robot, standoff=far[0].cell))
    unseen = [
        c
        for q in rec.clusters
        for c in q.unresolved
        if c
        not in {
            tuple(x)
            for s in rec.standoffs
            if tuple(s.cell) == tuple(v0.standoff)
            for x in s.visible
        }
    ]
    assert unseen
    assert "invisible_watch" in _codes(rec, _swap(ans, v0.robot, watch=[*v0.watch, unseen[0]]))
    assert "watch_not_unresolved" in _codes(rec, _swap(ans, v0.robot, watch=[(0, 0)]))
    assert "missing_dedicated_verifier" in _codes(
        rec, _swap(ans, v0.robot, role="Adapt", standoff=None, watch=[])
    )
    robots = {r.id: r for r in rec.robots}
    T = max(
        next(s for s in rec.standoffs if tuple(s.cell) == tuple(a.standoff)).reach[a.robot]
        for a in ver
    )
    early = [a for a in other if robots[a.robot].K is not None and robots[a.robot].K <= T]
    if early:
        assert "hold_timing" in _codes(rec, _swap(ans, early[0].robot, role="Hold"))
    late = [a for a in other if robots[a.robot].K is None and not robots[a.robot].delivered]
    if late:
        assert "adapt_timing" in _codes(rec, _swap(ans, late[0].robot, role="Adapt"))
    assert early or late


def test_close_rules_at_most_one_per_offpath_cluster():
    from vah.verification.record import ClusterInfo, RobotInfo, StandoffInfo, VInput

    r = [
        RobotInfo(
            id=i,
            position=(i, 0),
            pickup=(0, 0),
            dropoff=(i, 0),
            carrying=True,
            delivered=True,
            role="Idle",
            trajectory=[(i, 0)],
            K=None,
            blocked=False,
        )
        for i in range(2)
    ]
    rec = VInput(
        t=5,
        event="E3",
        rho=2,
        claim=[(5, 5)],
        observed=[],
        robots=r,
        scans=[],
        update=[0, 1],
        clusters=[ClusterInfo(id=0, impact=0, cells=[(5, 5)], unresolved=[(5, 5)])],
        standoffs=[
            StandoffInfo(cell=(5, 4), visible=[(5, 5)], reach={0: 3, 1: 4}),
            StandoffInfo(cell=(4, 5), visible=[(5, 5)], reach={0: 3, 1: 2}),
        ],
    )
    both = VAnswer(
        assignments=[
            Assignment(robot=0, role="Verify", standoff=(5, 4), watch=[(5, 5)]),
            Assignment(robot=1, role="Verify", standoff=(4, 5), watch=[(5, 5)]),
        ]
    )
    assert "close_overassigned" in _codes(rec, both)
    ans = DeterministicVerifier().assign(rec)
    assert validate(rec, ans) == []
    assert sorted(a.role for a in ans.assignments) == ["Rest", "Verify"]


# -- every violation code on one hand-built record -------------------------------------------
def _record(event="initial", update=(0, 1, 2), exclude=(), blocked0=False, role0=None, k1=10):
    from vah.verification.record import ClusterInfo, RobotInfo, StandoffInfo, VInput

    traj1 = [(1, y) for y in range(12)]
    traj1[10] = (9, 9)  # robot 1 first meets an (off-path) claimed cell after 10 steps
    robots = [
        RobotInfo(
            id=0,
            position=(4, 7),
            pickup=(0, 0),
            dropoff=(0, 9),
            carrying=False,
            delivered=False,
            role=role0,
            trajectory=[(4, 7), (4, 6), (4, 5), (5, 5)],
            K=3,
            blocked=blocked0,
            blocked_by=[0] if blocked0 else [],
        ),
        RobotInfo(
            id=1,
            position=(1, 0),
            pickup=(0, 0),
            dropoff=(1, 11),
            carrying=True,
            delivered=False,
            role=None,
            trajectory=traj1,
            K=k1,
            blocked=False,
        ),
        RobotInfo(
            id=2,
            position=(9, 7),
            pickup=(0, 0),
            dropoff=(9, 7),
            carrying=True,
            delivered=True,
            role="Idle",
            trajectory=[(9, 7)],
            K=None,
            blocked=False,
        ),
    ]
    return VInput(
        t=3,
        event=event,
        rho=2,
        claim=[(5, 5), (9, 9)],
        observed=[],
        robots=robots,
        scans=[],
        update=list(update),
        clusters=[
            ClusterInfo(id=0, impact=1, cells=[(5, 5)], unresolved=[(5, 5)]),
            ClusterInfo(id=1, impact=0, cells=[(9, 9)], unresolved=[(9, 9)]),
        ],
        standoffs=[
            StandoffInfo(cell=(5, 4), visible=[(5, 5)], reach={0: 3, 1: 4}),
            StandoffInfo(cell=(4, 5), visible=[(5, 5)], reach={0: 2}),
            StandoffInfo(cell=(9, 8), visible=[(9, 9)], reach={1: 2, 2: 1}),
            StandoffInfo(cell=(8, 9), visible=[(9, 9)], reach={1: 3, 2: 2}),
        ],
        exclude=list(exclude),
    )


V0 = Assignment(robot=0, role="Verify", standoff=(4, 5), watch=[(5, 5)])
H1, H2 = Assignment(robot=1, role="Hold"), Assignment(robot=2, role="Hold")


def test_hand_built_record_valid_answer_and_deterministic_agree():
    rec = _record()
    assert validate(rec, VAnswer(assignments=[V0, Assignment(robot=1, role="Adapt"), H2])) == []
    assert validate(rec, DeterministicVerifier().assign(rec)) == []


@pytest.mark.parametrize(
    "code, record, assignments, extra",
    [
        ("duplicate_robot", {}, [V0, H1, H1, H2], {}),
        (
            "duplicate_standoff",
            {},
            [
                Assignment(robot=0, role="Verify", standoff=(5, 4), watch=[(5, 5)]),
                Assignment(robot=1, role="Verify", standoff=(5, 4), watch=[(5, 5)]),
                H2,
            ],
            {},
        ),
        (
            "unreachable_standoff",
            {},
            [
                Assignment(robot=0, role="Verify", standoff=(9, 8), watch=[(9, 9)]),
                Assignment(robot=1, role="Adapt"),
                H2,
            ],
            {},
        ),
        (
            "idle_dispatched",
            {},
            [
                V0,
                Assignment(robot=1, role="Adapt"),
                Assignment(robot=2, role="Verify", standoff=(9, 8), watch=[(9, 9)]),
            ],
            {},
        ),
        ("missing_standoff", {}, [Assignment(robot=0, role="Verify", watch=[(5, 5)]), H1, H2], {}),
        (
            "unexpected_standoff",
            {},
            [V0, Assignment(robot=1, role="Adapt", standoff=(5, 4)), H2],
            {},
        ),
        (
            "excluded_standoff",
            {"exclude": [(4, 5)]},
            [V0, Assignment(robot=1, role="Adapt"), H2],
            {},
        ),
        ("empty_watch", {}, [Assignment(robot=0, role="Verify", standoff=(4, 5)), H1, H2], {}),
        (
            "deferred_cluster",
            {},
            [V0, Assignment(robot=1, role="Verify", standoff=(9, 8), watch=[(9, 9)]), H2],
            {},
        ),
        ("false_split", {}, [V0, Assignment(robot=1, role="Adapt"), H2], {"split_clusters": [0]}),
        ("hold_unwatched", {}, [V0, H1, H2], {}),
        (
            "hold_timing",
            {},
            [
                Assignment(robot=0, role="Hold"),
                Assignment(robot=1, role="Verify", standoff=(5, 4), watch=[(5, 5)]),
                H2,
            ],
            {},
        ),
        ("adapt_timing", {"k1": None}, [V0, Assignment(robot=1, role="Adapt"), H2], {}),
        ("e1_not_adapt", {"event": "E1", "update": (0,)}, [Assignment(robot=0, role="Hold")], {}),
        (
            "close_no_verifier",
            {"event": "E3", "update": (2,), "blocked0": True},
            [Assignment(robot=2, role="Rest")],
            {},
        ),
        (
            "job_robot_rest",
            {"event": "E3", "update": (0, 2)},
            [Assignment(robot=0, role="Rest"), Assignment(robot=2, role="Rest")],
            {},
        ),
    ],
)
def test_validator_code(code, record, assignments, extra):
    rec = _record(**record)
    codes = {v.code for v in validate(rec, VAnswer(assignments=assignments, **extra))}
    assert code in codes, codes


def test_records_built_without_validation_dump_as_validated_ones():
    """`build_record` constructs V's record with `trusted` (no re-validation): every
    record a run writes must validate, and dump exactly as the validated model does."""
    from vah.runner import RunConfig, run
    from vah.verification import VInput

    for cat, seed, method in (("high", 3, "vah"), ("mixed", 5, "vah-plus")):
        res = run(RunConfig(robots=12, category=cat, seed=seed, method=method))
        calls = res.trace["verifier_calls"]
        assert calls
        for c in calls:
            if method == "vah":
                again = VInput.model_validate(c["input"])
                assert again.model_dump(mode="json") == c["input"]
            else:
                assert c["input"]["robots"] and c["valid"]


def test_trusted_needs_every_field():
    import pytest

    from vah.verification import ScanInfo

    with pytest.raises(TypeError, match="missing"):
        ScanInfo.trusted(robot=1, position=(0, 0))
    s = ScanInfo.trusted(robot=1, position=(0, 0), claimed_seen=[(1, 2)])
    assert s == ScanInfo(robot=1, position=(0, 0), claimed_seen=[(1, 2)])


def test_standoff_visibility_memo_is_per_grid_and_claim():
    """`standoffs` keeps its last candidate maps by (grid, visibility, U, X_t, parked):
    the same answers as a fresh computation, another grid or claim never shares one."""
    from vah.sensing import visibility
    from vah.verification import standoffs
    from vah.verification.standoffs import _VISIBLE
    from vah.world import load_layout

    lay = load_layout(None, robots=4, seed=0)
    g = lay.grid
    vis = visibility(g, 2)
    free = [c for c in range(g.size) if not g.blocked[c]]
    U = frozenset(free[100:104])
    a = standoffs(g, vis, U, U, [free[0]] * 4, [], [0])
    b = standoffs(g, vis, U, U, [free[0]] * 4, [], [0])
    assert a.visible is b.visible  # kept
    _VISIBLE.clear()
    c = standoffs(g, vis, U, U, [free[0]] * 4, [], [0])
    assert c.visible == a.visible and c.visible is not a.visible
    U2 = frozenset(free[200:203])
    d = standoffs(g, vis, U2, U2, [free[0]] * 4, [], [0])
    assert set().union(*d.visible.values()) <= U2
    assert all(d.visible[u] == vis.seen_sets[u] & U2 for u in d.visible)


def test_standoff_rows_read_like_the_dicts_they_replace():
    """`standoffs` keeps d_i(u) as rows of the distance matrix (`_Row`): each reads as
    the dict {u: d for feasible u} in stand-off order -- items, keys, lookups, ``in``,
    ``len``, ``get``, equality -- and an absent robot or stand-off is absent; a robot
    that reaches none reads as the empty dict."""
    import numpy as np

    from vah.verification.standoffs import _Rows
    from vah.world import INF

    rng = np.random.default_rng(5)
    robots, us = [7, 3, 9], [40, 12, 33, 5]
    mat = rng.integers(0, 9, size=(3, 4))
    mat[rng.random((3, 4)) < 0.4] = INF
    mat[1] = INF
    rows = _Rows(robots, us, mat)
    assert rows[3] == {} and not rows[3] and rows[7] and rows[9]
    for k, i in enumerate(robots):
        want = {u: int(d) for u, d in zip(us, mat[k], strict=True) if d < INF}
        got = rows[i]
        assert list(got.items()) == list(want.items())
        assert list(got) == list(want) and len(got) == len(want) and got == want
        assert bool(got) == bool(want)
        for u in [*us, 99]:
            assert (u in got) == (u in want)
            assert got.get(u) == want.get(u)
    assert rows.get(4, {}) == {} and list(rows) == robots
    from vah.verification.standoffs import _Row

    assert not _Row(us, {u: j for j, u in enumerate(us)}, [INF] * 4) and not _Row([], {}, [])
