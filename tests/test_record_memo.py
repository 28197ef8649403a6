"""V's input record reuses parts from call to call (`vah.methods.vah.build_record`): every
record a run builds must equal one built from scratch, with no memo, at the same state."""

from __future__ import annotations

import hashlib

import pytest

import vah.methods.vah as vah_mod
import vah.methods.vah_plus as plus_mod
import vah.verification.record as record_mod
from vah.planning.trajectory import Trajectory
from vah.runner import RunConfig, run
from vah.verification import standoffs
from vah.verification.record import dump_json_spliced
from vah.verification.standoffs import Standoffs
from vah.world import INF


@pytest.mark.parametrize(
    ("robots", "seed", "category", "method", "extra"),
    [
        (12, 3, "high", "vah", {}),
        (20, 4, "mixed", "vah", {"record_inputs": "digest"}),
        (16, 5, "mixed", "vah-plus", {}),
        # repeated claims: X_t grows as well as shrinks (K_i's memo starts a new epoch)
        (12, 6, "kill", "vah", {"claims": 3, "record_inputs": "digest"}),
    ],
)
def test_every_record_equals_one_built_without_the_memo(
    monkeypatch, robots, seed, category, method, extra
):
    """Each record equals one built from scratch; each robot's K_i is the first step of
    its trajectory in X_t = X minus X_t^obs (read from the record alone); a digest run's
    SHA-256 is that of the record's whole JSON (its spliced bytes, `dump_json_spliced`)."""
    built = vah_mod.build_record
    checked = []
    grew = []
    reused = []  # entries shared with the record before (`build_record`'s robot_entries)
    last: dict[int, object] = {}

    plans: dict[int, object] = {}
    same_cells = []  # robots with a new plan of the cells of their plan at the record before

    def both(fleet, *args, **kw):
        # a resting robot's plan remade with the same cells (`Fleet.set_target` keeps
        # the object of a robot waiting on its cell; other writers may not): its parts
        # are kept, and the record still equals the fresh one
        for r in fleet.robots:
            if r.delivered and r.plan.end <= fleet.t:
                r.plan = Trajectory(r.plan.t0, r.plan.cells)
                break
        same_cells.append(
            sum(
                1
                for i, r in enumerate(fleet.robots)
                if i in plans and r.plan is not plans[i] and r.plan.cells == plans[i].cells
            )
        )
        plans.update(enumerate(r.plan for r in fleet.robots))
        rec = built(fleet, *args, **kw)
        memo = fleet._record_memo
        fleet._record_memo = {}
        try:
            fresh = built(fleet, *args, **kw)
        finally:
            fleet._record_memo = memo
        assert rec.model_dump(mode="json") == fresh.model_dump(mode="json")
        xt = set(rec.claim) - set(rec.observed)
        for ri in rec.robots:
            hit = [k for k, c in enumerate(ri.trajectory) if c in xt]
            want = None if ri.delivered or not hit else hit[0]
            got = ri.K
            assert got == want
        if not fleet.full_inputs and method == "vah":
            raw = rec.model_dump_json().encode()
            made = fleet._record_memo["trajectory_json"]
            assert made[0] is rec and dump_json_spliced(rec, made[1]) == raw  # the fast path
            if record_mod._native is not None:  # robots, scans, claim and clusters from C
                assert record_mod._robots_json(rec.robots, made[1]) is not None
                assert record_mod._scans_json(rec.scans) is not None
                assert record_mod._head_json(rec) is not None
            if record_mod._native is not None and rec.standoffs:  # stand-offs from C
                so = record_mod._standoffs_json(rec.standoffs)
                assert so is not None and b',"standoffs":' + so + b',"update":[' in raw
            entry = vah_mod._input_entry(fleet, rec)
            assert entry == {
                "input_digest": hashlib.sha256(raw).hexdigest(),
                "input_bytes": len(raw),
            }
        grew.append(len(rec.claim))
        checked.append(args[0])
        reused.append(sum(last.get(ri.id) is ri for ri in rec.robots))
        last.update((ri.id, ri) for ri in rec.robots)
        return rec

    monkeypatch.setattr(vah_mod, "build_record", both)
    monkeypatch.setattr(plus_mod, "build_record", both)
    cfg = RunConfig(robots=robots, seed=seed, category=category, method=method, **extra)
    res = run(cfg)
    assert res.status == "ok"
    assert len(checked) >= 2 and "initial" in checked
    assert sum(reused) > 0  # the reuse path is taken (and equals the fresh record above)
    # robots given a new plan of the same cells keep their parts
    assert sum(same_cells) > 0 or category == "high"
    if extra.get("claims", 1) > 1:
        assert max(grew) > min(grew)  # a later claim added cells to X


def test_by_standoff_is_the_inverse_of_dist_in_robot_order():
    from vah.sensing import visibility
    from vah.world import load_layout

    lay = load_layout(None, robots=4, seed=0)
    g = lay.grid
    vis = visibility(g, 2)
    free = [c for c in range(g.size) if not g.blocked[c]]
    U = frozenset(free[100:106])
    pos = [free[0], free[40], free[300], free[500]]
    # robot 3 walled in by held cells: it reaches no stand-off, the others every one
    pen = frozenset(g.neighbours[pos[3]])
    infeasible = False
    for robots, held in (([0, 1, 2, 3], frozenset()), ([3, 1], frozenset()), ([0, 3, 2], pen)):
        so = standoffs(g, vis, U, U, pos, [], robots, held=held)
        infeasible |= any(u not in so.dist[i] for i in robots for u in so.visible)
        want: dict[int, dict[int, int]] = {}
        for i in robots:
            for u, d in so.dist[i].items():
                want.setdefault(u, {})[i] = d
        for order in (robots, list(reversed(robots))):
            got = so.by_standoff(order)
            plain = Standoffs(so.visible, so.dist).by_standoff(order)  # no columns kept
            assert got == plain
            assert {u: sorted(r.items()) for u, r in got.items()} == {
                u: sorted(r.items()) for u, r in want.items()
            }
            assert all(list(r) == [i for i in order if i in r] for r in got.values())
        # the array of d_i(u) the initial call prices from: with columns kept or not
        us = so.cells()[::2]
        m = so.matrix(robots, us)
        assert m.shape == (len(robots), len(us))
        assert (m == Standoffs(so.visible, so.dist).matrix(robots, us)).all()
        for r, i in enumerate(robots):
            assert m[r].tolist() == [so.dist[i].get(u, INF) for u in us]
    assert infeasible  # the arrays and inverses had infeasible pairs to leave out


def test_unreachable_is_reachable_asked_robot_by_robot():
    """`Fleet.unreachable` (one labelling for every robot) answers as `Fleet.reachable` does,
    robots on a parked cell and robots with nothing to reach included."""
    import random

    from vah.runner.scenario import get_layout, get_scenario, new_fleet

    sc = get_scenario(get_layout(None, 20), 20)
    fleet = new_fleet(sc, sc.T_nom // 3)
    rng = random.Random(0)
    free = [c for c in range(fleet.grid.size) if not fleet.grid.blocked[c]]
    seen_false = seen_parked = 0
    for trial in range(30):
        walls = frozenset(rng.sample(free, 40 * (trial % 4)))
        parked = frozenset(rng.sample([r.pos for r in fleet.robots], trial % 6))
        asks = [(i, fleet.job_waypoints(i)) for i in range(fleet.n)]
        asks.append((0, ()))
        want = [i for i, tg in asks if not fleet.reachable(i, tg, walls, parked)]
        assert fleet.unreachable(asks, walls, parked) == want
        seen_false += bool(want)
        seen_parked += any(fleet.robots[i].pos in parked for i, _ in asks)
    assert seen_false and seen_parked


def _lazy_adapt_by_legs(fleet, routes, i, K, slack):
    """`vah.methods.vah.lazy_adapt` as first written: each step's remaining route summed
    leg by leg."""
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

    def rest(k, leg):
        c, total = cells[k], 0
        for j in range(leg, len(wp)):
            d = dist[j][c]
            if d >= INF:
                return INF
            total, c = total + d, wp[j]
        return total

    leg, moves, best, by = 0, 0, None, None
    for k in range(K):
        c = cells[k]
        if k and (c in walls):
            break
        if k and c != cells[k - 1]:
            moves += 1
        while leg < len(wp) - 1 and c == wp[leg]:
            leg += 1
        r = rest(k, leg)
        if r >= INF:
            continue
        if best is None:
            best = moves + r
        if moves + r <= best + slack:
            by = k
    return sees, by


@pytest.mark.parametrize(("robots", "seed", "category"), [(12, 3, "high"), (20, 4, "mixed")])
def test_lazy_adapt_is_the_leg_by_leg_sum(monkeypatch, robots, seed, category):
    """`lazy_adapt` (one tail sum per leg) answers as the leg-by-leg sum per step did."""
    real = vah_mod.lazy_adapt
    answers = []

    def both(fleet, routes, i, K, slack):
        got = real(fleet, routes, i, K, slack)
        assert got == _lazy_adapt_by_legs(fleet, routes, i, K, slack)
        answers.append(got)
        return got

    monkeypatch.setattr(vah_mod, "lazy_adapt", both)
    res = run(RunConfig(robots=robots, seed=seed, category=category, method="vah"))
    assert res.status == "ok"
    assert any(by is not None for _, by in answers)  # some robot has a detour step


@pytest.mark.parametrize(
    ("layout", "robots", "seed", "category", "extra"),
    [
        (None, 12, 3, "high", {}),
        (None, 20, 4, "mixed", {"record_inputs": "digest"}),
        # robots that wait on their plans (k moves on, the cell does not)
        ("warehouse-10-20-10-2-1.map", 60, 1, "kill", {}),
    ],
)
def test_the_compiled_reuse_loops_answer_as_the_python_ones(
    monkeypatch, maps_dir, layout, robots, seed, category, extra
):
    """`_dump.reuse_rows` and `_dump.reuse_scans` (build_record's reuse of its entries)
    give the Python loops' entries (the same objects), JSON pieces, robots to rebuild
    and memo, at every call of a run; both paths are taken."""
    nat = vah_mod._dump
    if nat is None:
        pytest.skip("vah.verification._dump is not built")
    seen = {"kept": 0, "made": 0, "scans_kept": 0, "moved": 0}

    def same(a: list, b: list) -> bool:
        return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))

    class Both:
        def reuse_rows(self, robots, jobs, fast, upd, blocked, xt, epoch, t, digest):
            ref = dict(fast)
            want = vah_mod._reuse_rows(robots, jobs, ref, upd, blocked, xt, epoch, t, digest)
            got = nat.reuse_rows(robots, jobs, fast, upd, blocked, xt, epoch, t, digest)
            assert got[2] == want[2]
            assert same(got[0], want[0]) and same(got[1], want[1])
            assert fast.keys() == ref.keys()
            assert all(same(list(fast[i]), list(ref[i])) for i in fast)
            seen["kept"] += len(robots) - len(got[2])
            seen["made"] += len(got[2])
            return got

        def reuse_scans(self, robots, memo):
            got = nat.reuse_scans(robots, memo)
            kept = [i for i, r in enumerate(robots) if i in memo and memo[i][0] == r.pos]
            assert got[1] == [i for i in range(len(robots)) if i not in kept]
            assert all(got[0][i] is memo[i][1] for i in kept)
            assert all(got[0][i] is None for i in got[1])
            seen["scans_kept"] += len(kept)
            seen["moved"] += len(got[1])
            return got

    monkeypatch.setattr(vah_mod, "_dump", Both())
    path = str(maps_dir / layout) if layout else None
    cfg = RunConfig(layout=path, robots=robots, seed=seed, category=category, method="vah")
    res = run(cfg.model_copy(update=extra))
    assert res.status == "ok"
    assert min(seen.values()) > 0, seen


def test_the_python_reuse_loops_give_the_compiled_loops_trace(monkeypatch):
    """Without the compiled module the same run gives the same calls and metrics."""
    cfg = RunConfig(robots=20, seed=4, category="mixed", method="vah", record_inputs="digest")
    a = run(cfg)
    monkeypatch.setattr(vah_mod, "_dump", None)
    b = run(cfg)
    assert a.trace["verifier_calls"] == b.trace["verifier_calls"]
    assert a.metrics == b.metrics
