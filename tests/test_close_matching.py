"""The close answer of the deterministic V (`DeterministicVerifier._close`) finds each
robot's best stand-off per target with array updates: at every close call of real runs it
must answer what the plain loop it replaced answers (per robot the least (-seen, d, u)
over the stand-offs that see the target, one Hungarian assignment)."""

from __future__ import annotations

import numpy as np
import pytest

from vah.runner import RunConfig, run
from vah.verification.deterministic import _BIG, DeterministicVerifier, _cells
from vah.verification.record import Assignment, VAnswer
from vah.verification.roles import Role
from vah.world.lsap import linear_sum_assignment


def plain_close(record) -> VAnswer:
    robots = {r.id: r for r in record.robots}
    upd = list(record.update)
    watched: set[tuple] = set()
    for other in record.robots:
        if other.role == Role.VERIFY and other.id not in upd:
            watched.update(tuple(c) for c in other.watch)
    blocking = {q for r in record.robots if r.blocked and not r.delivered for q in r.blocked_by}
    done = all(r.delivered for r in record.robots)
    targets = [
        q
        for q in record.clusters
        if q.unresolved and (done or q.id in blocking) and not _cells(q.unresolved) <= watched
    ]
    busy = _cells(record.busy_standoffs)
    so = [s for s in record.standoffs if tuple(s.cell) not in busy]
    cost = np.full((len(targets), len(upd)), _BIG)
    pick = {}
    for a, q in enumerate(targets):
        cells = _cells(q.unresolved) - watched
        for b, r in enumerate(upd):
            opts = [
                (-len(_cells(s.visible) & cells), s.reach[r], tuple(s.cell))
                for s in so
                if _cells(s.visible) & cells and s.reach.get(r) is not None
            ]
            if opts:
                key = min(opts)
                cost[a, b] = key[0] * 10_000 + key[1]
                pick[(a, b)] = key[2]
    out = {}
    used: set[tuple] = set()
    if targets and upd:
        rows, cols = linear_sum_assignment(cost)
        for a, b in sorted(zip(rows, cols, strict=True)):
            if cost[a, b] >= _BIG:
                continue
            r, u = upd[int(b)], pick[(int(a), int(b))]
            if u in used:
                continue
            used.add(u)
            s = next(x for x in so if tuple(x.cell) == u)
            w = sorted(_cells(s.visible) & _cells(targets[int(a)].unresolved))
            out[r] = Assignment(robot=r, role=Role.VERIFY, standoff=u, watch=[list(c) for c in w])
    for r in upd:
        if r not in out:
            out[r] = Assignment(robot=r, role=Role.REST if robots[r].delivered else Role.ADAPT)
    return VAnswer(assignments=[out[r] for r in upd])


@pytest.mark.parametrize(
    ("layout", "robots", "seed", "category"),
    [
        (None, 12, 0, "mixed"),
        (None, 20, 0, "mixed"),
        ("warehouse-10-20-10-2-1.map", 60, 1, "kill"),
        ("warehouse-10-20-10-2-1.map", 60, 3, "mixed"),
    ],
)
def test_close_answers_as_the_plain_loop(monkeypatch, maps_dir, layout, robots, seed, category):
    real = DeterministicVerifier._close
    seen = {"calls": 0, "verifiers": 0}

    def both(self, record):
        got = real(self, record)
        assert got == plain_close(record), record.t
        seen["calls"] += 1
        seen["verifiers"] += sum(a.role == "Verify" for a in got.assignments)
        return got

    monkeypatch.setattr(DeterministicVerifier, "_close", both)
    path = str(maps_dir / layout) if layout else None
    res = run(RunConfig(layout=path, robots=robots, seed=seed, category=category, method="vah"))
    assert res.status == "ok"
    assert seen["calls"] >= 1 and seen["verifiers"] >= 1, seen


def test_plain_assignments_are_made_once_per_robot_and_role():
    v = DeterministicVerifier()
    a = v._plain(3, Role.ADAPT)
    assert a == Assignment(robot=3, role=Role.ADAPT)
    assert v._plain(3, Role.ADAPT) is a
    assert v._plain(3, Role.REST) is not a and v._plain(3, Role.REST).role == "Rest"
