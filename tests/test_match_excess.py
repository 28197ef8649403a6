"""The excess matching of the deterministic V (`DeterministicVerifier._match_excess`)
builds its per-bound matrices incrementally and scores each distinct answer once: on
every call of real runs it must return what the plain loop of its docstring returns
(every pair's best option under T rebuilt from scratch, every answer scored)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.runner import RunConfig, run
from vah.verification.deterministic import DeterministicVerifier, _excess_events, _least_cost
from vah.verification.record import StandoffInfo
from vah.world.lsap import linear_sum_assignment


def plain_match_excess(v: DeterministicVerifier, record, tasks, robots):
    so = {tuple(s.cell): s for s in record.standoffs}
    info = {r.id: r for r in record.robots}
    watch_all = frozenset().union(*(t[2] for t in tasks))

    def forced(r, T, watched):
        ri = info[r]
        if ri.delivered or ri.K is None:
            return 0
        if ri.K <= T or tuple(ri.trajectory[ri.K]) not in watched:
            lazy_sees = ri.sees_first is not None and ri.detour_by is not None
            if v.lazy and lazy_sees and ri.sees_first <= ri.detour_by:
                return 0
            return ri.adapt_cost or 0
        return 0

    opts = {
        (a, b): [(so[u].travel(r), so[u].cost(r), u) for u in allowed if r in so[u].reach]
        for a, (_, allowed, _) in enumerate(tasks)
        for b, r in enumerate(robots)
    }
    bounds = sorted({d for o in opts.values() for d, _, _ in o})
    best_key, best_got = None, {}
    for T in bounds:
        cost = np.zeros((len(tasks), len(robots)))
        pick = {}
        for (a, b), o in opts.items():
            under = [(c, d, u) for d, c, u in o if d <= T]
            if under:
                c, _, u = min(under)
                cost[a, b] = c - forced(robots[b], T, watch_all) - 1e7
                pick[(a, b)] = u
        rows, cols = linear_sum_assignment(cost)
        got = {
            int(a): (robots[int(b)], pick[(int(a), int(b))])
            for a, b in zip(rows, cols, strict=True)
            if (int(a), int(b)) in pick
        }
        got = v._distinct(so, tasks, got, lambda s, r: s.cost(r))
        verifiers = {r for r, _ in got.values()}
        watched = frozenset().union(*(tasks[a][2] for a in got)) if got else frozenset()
        t_act = max((so[u].travel(r) for r, u in got.values()), default=0)
        total = sum(so[u].cost(r) for r, u in got.values())
        total += sum(forced(r, t_act, watched) for r in robots if r not in verifiers)
        key = (-len(got), total, t_act)
        if best_key is None or key < best_key:
            best_key, best_got = key, got
    return best_got


@pytest.mark.parametrize(
    ("robots", "seed", "category"),
    [(12, 0, "mixed"), (20, 4, "high"), (20, 7, "mixed"), (16, 2, "low")],
)
def test_excess_matching_equals_the_plain_loop(monkeypatch, robots, seed, category):
    real = DeterministicVerifier._match_excess
    calls = []

    def both(self, record, tasks, robots_):
        got = real(self, record, tasks, robots_)
        assert got == plain_match_excess(self, record, tasks, robots_)
        calls.append(len(got))
        return got

    monkeypatch.setattr(DeterministicVerifier, "_match_excess", both)
    res = run(RunConfig(robots=robots, seed=seed, category=category, method="vah"))
    assert res.status == "ok"
    assert calls and max(calls) >= 1  # some call staffed a task


def loop_events(so, tasks, robots):
    """The options loop `_excess_events` replaced: bound -> [(task, column, c, u)]."""
    events: dict[int, list] = {}
    bounds: set[int] = set()
    col = {r: b for b, r in enumerate(robots)}
    for a, (_, allowed, _) in enumerate(tasks):
        per: dict[int, list] = {}
        for u in allowed:
            s = so[u]
            for r, d_u in s.reach.items():
                b = col.get(r)
                if b is None:
                    continue
                if r in s.on_path:
                    opt = (s.on_path[r], 0, u)
                else:
                    opt = (s.arrival.get(r, d_u), s.excess.get(r, s.detour.get(r, d_u)), u)
                per.setdefault(b, []).append(opt)
        for b in sorted(per):
            cur = None
            for d, c, u in sorted(per[b]):
                if cur is None or (c, d, u) < cur:
                    cur = (c, d, u)
                    events.setdefault(d, []).append((a, b, c, u))
                bounds.add(d)
    return sorted(bounds), events


small = st.integers(0, 6)
standoff = st.builds(
    lambda cell, reach, arr, det, exc, onp: StandoffInfo(
        cell=cell,
        visible=[],
        reach=reach,
        arrival={r: v for r, v in arr.items() if r in reach},
        detour=det,
        excess=exc,
        on_path={r: v for r, v in onp.items() if r in reach},
    ),
    st.tuples(st.integers(0, 5), st.integers(0, 5)),
    *(st.dictionaries(st.integers(0, 7), small, max_size=6) for _ in range(5)),
)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(standoff, min_size=1, max_size=5, unique_by=lambda s: s.cell),
    st.lists(st.integers(0, 7), min_size=1, max_size=6, unique=True),
    st.data(),
)
def test_excess_events_equal_the_options_loop(sos, robots, data):
    so = {tuple(s.cell): s for s in sos}
    cells = list(so)
    tasks = [
        (q, data.draw(st.lists(st.sampled_from(cells), min_size=1, unique=True)), frozenset())
        for q in range(data.draw(st.integers(1, 3)))
    ]
    bounds, events = loop_events(so, tasks, robots)
    got = _excess_events(so, tasks, robots)
    if not events:
        assert got is None
        return
    assert got is not None
    b, at, ea, eb, ec, eu, us = got
    assert b == bounds
    for k, T in enumerate(b):
        mine = [
            (int(ea[x]), int(eb[x]), int(ec[x]), us[int(eu[x])]) for x in range(at[k], at[k + 1])
        ]
        assert mine == events.get(T, [])


@settings(max_examples=200, deadline=None)
@given(standoff, st.sets(st.integers(0, 7)))
def test_least_cost_is_the_cheapest_robots_cost(s, rs):
    want = min((s.cost(r) for r in s.reach if r in rs), default=None)
    assert _least_cost(s, rs) == want
