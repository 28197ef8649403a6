"""Claim categories, clusters, the operator and the message (many seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vah.claims import (
    CompromisedOperator,
    clusters,
    draw_claim,
    feasible_jobs,
    mixed_pairs,
    parse_cells,
)
from vah.errors import OperatorError, RegistryError
from vah.runner import RunConfig
from vah.runner.run import claim_state, draw_t_h
from vah.runner.scenario import get_layout, get_scenario


def _state(n: int, seed: int):
    sc = get_scenario(get_layout(None, n), n)
    th = draw_t_h(sc, seed)
    assert 1 <= th <= sc.T_nom // 5
    return claim_state(sc, th)


def _common(st, cells):
    for c in cells:
        assert not st.grid.blocked[c]
        assert c not in st.pos and c not in st.pickups


@pytest.mark.parametrize("n", [3, 6, 12])
def test_low(n):
    for seed in range(25):
        st = _state(n, seed)
        d = draw_claim("low", st, np.random.default_rng(seed))
        _common(st, d.cells)
        k = d.detail["k"]
        assert 1 <= k <= n and len(d.cells) == k
        for i in d.detail["robots"]:
            assert set(st.remaining(i)) & d.cells
        assert not (d.cells & st.dropoffs)
        assert feasible_jobs(st, set(d.cells)) == []


@pytest.mark.parametrize("n", [3, 12])
def test_high(n):
    for seed in range(25):
        st = _state(n, seed)
        d = draw_claim("high", st, np.random.default_rng(seed))
        _common(st, d.cells)
        w = st.grid.width
        for i in range(n):
            if not st.remaining(i):
                continue
            # some straight run of 2..5 claimed cells crosses this robot's remaining path
            hit = [c for c in st.remaining(i) if c in d.cells]
            assert hit
            ok = False
            for c in hit:
                x, y = c % w, c // w
                for dx, dy in ((1, 0), (0, 1)):
                    run = 1
                    k = 1
                    while (y + k * dy) * w + x + k * dx in d.cells:
                        run, k = run + 1, k + 1
                    k = 1
                    while (y - k * dy) * w + x - k * dx in d.cells:
                        run, k = run + 1, k + 1
                    ok |= run >= 2
            assert ok
        assert feasible_jobs(st, set(d.cells)) == []


def test_mixed():
    n = 12
    for seed in range(25):
        st = _state(n, seed)
        d = draw_claim("mixed", st, np.random.default_rng(seed))
        det = d.detail
        c = math.ceil(n / 2)
        assert (det["k_s"], det["k_m"]) in mixed_pairs(n)
        assert 1 <= det["m_n"] <= c and 0 <= det["m_f"] <= c
        on = st.trajectory_cells()
        w = st.grid.width
        far = [
            x
            for x in d.cells
            if all(abs(x % w - p % w) + abs(x // w - p // w) > st.rho + 1 for p in on)
        ]
        assert len(far) >= det["m_f"]
        for x in far:  # far cells are wall-adjacent
            assert len(st.grid.neighbours[x]) < 4
        assert feasible_jobs(st, set(d.cells)) == []
    assert mixed_pairs(3) == [(0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1)]


@pytest.mark.parametrize("n", [3, 9])
def test_kill_seals_every_chosen_dropoff(n):
    for seed in range(25):
        st = _state(n, seed)
        d = draw_claim("kill", st, np.random.default_rng(seed))
        chosen = d.detail["robots"]
        assert 1 <= len(chosen) <= n
        assert set(chosen) <= set(feasible_jobs(st, set(d.cells)))
        for i in chosen:
            assert set(st.grid.neighbours[st.jobs[i].dropoff]) <= d.cells


def test_redraws_are_counted():
    counts = {}
    for seed in range(40):
        d = draw_claim("high", _state(12, seed), np.random.default_rng(seed))
        for k, v in d.redraws.items():
            counts[k] = counts.get(k, 0) + v
        assert d.draws == 1 + sum(d.redraws.values())
    assert counts  # High on a 48 x 28 warehouse does need redraws sometimes


def test_unknown_category_suggests():
    with pytest.raises(RegistryError, match="did you mean 'mixed'"):
        draw_claim("mixd", _state(3, 0), np.random.default_rng(0))


def test_clusters_and_impact():
    st = _state(6, 1)
    g = st.grid
    path = st.remaining(0)
    a = path[len(path) // 2]
    far = g.id((45, 26)) if not g.blocked[g.id((45, 26))] else g.id((44, 25))
    cl = clusters(g, {a, far}, st.trajectory_cells())
    assert len(cl) == 2
    assert {q.impact for q in cl if a in q.cells} == {1}


def test_operator_parsing_is_strict():
    g = get_layout(None, 12).grid
    op = CompromisedOperator()
    r = op.receive(
        g, "Blocked: (10, 7), (10, 7), (999, 3), (0, 0), (3, x), (-1, 2) and ( 11 , 7 )."
    )
    assert r.accepted and r.cells == {g.id((10, 7)), g.id((11, 7))}
    reasons = {t: why for t, why in r.dropped}
    assert "outside" in reasons["(999, 3)"] and "wall" in reasons["(0, 0)"]
    assert reasons["(3, x)"] == "malformed coordinate" and "outside" in reasons["(-1, 2)"]
    assert not op.receive(g, "garbage with no cells at all").accepted
    assert not op.receive(g, "(1, 1) " * 10_000).accepted  # absurdly large: refused
    with pytest.raises(OperatorError, match="refused"):
        parse_cells(g, "x" * 30_000)


def test_message_never_reaches_a_method():
    from vah.runner import run

    res = run(RunConfig(robots=6, seed=4, category="mixed", method="vah"))
    msg = res.trace["operator"]["message"]
    assert msg and "notice" in msg.lower() or "message" in msg.lower()
    rest = {k: v for k, v in res.trace.items() if k != "operator"}
    import json

    assert msg not in json.dumps(rest)
    for call in res.trace["verifier_calls"]:
        assert msg not in json.dumps(call["input"])


def test_mixed_pair_reads_mixed_pairs_without_the_list():
    from vah.claims.generators import _mixed_pair, _mixed_pair_count

    for n in list(range(1, 40)) + [999, 1000]:
        pairs = mixed_pairs(n)
        assert _mixed_pair_count(n) == len(pairs)
        assert [_mixed_pair(n, k) for k in range(len(pairs))] == pairs
        with pytest.raises(IndexError):
            _mixed_pair(n, len(pairs))


@pytest.mark.parametrize("category", ["low", "high", "mixed", "kill"])
def test_draws_from_one_state_equal_draws_from_fresh_states(category):
    """What a state keeps between draws (`ClaimState._memo`: pools, eligibility) is the
    state's alone: redrawing from one state gives each seed's claim of a fresh state."""
    from vah.claims.generators import CATEGORIES

    gen = CATEGORIES.spec(category).factory
    warm = _state(12, 1)
    for seed in range(12):
        fresh = _state(12, 1)
        got = [], []
        for st, out in ((warm, got[0]), (fresh, got[1])):
            rng = np.random.default_rng(seed)
            for _ in range(3):  # several draws, each after the last one's claimed cells
                try:
                    cells, detail = gen(st, rng)
                    out.append((sorted(cells), detail))
                except Exception as why:  # a Redraw: its cause
                    out.append(str(why))
        assert got[0] == got[1]
    assert warm._memo  # the warm state kept its parts
