"""V's input record reuses parts from call to call (`vah.methods.vah.build_record`): every
record a run builds must equal one built from scratch, with no memo, at the same state."""

from __future__ import annotations

import pytest

import vah.methods.vah as vah_mod
import vah.methods.vah_plus as plus_mod
from vah.runner import RunConfig, run
from vah.verification import standoffs
from vah.verification.standoffs import Standoffs


@pytest.mark.parametrize(
    ("robots", "seed", "category", "method"),
    [(12, 3, "high", "vah"), (20, 4, "mixed", "vah"), (16, 5, "mixed", "vah-plus")],
)
def test_every_record_equals_one_built_without_the_memo(
    monkeypatch, robots, seed, category, method
):
    built = vah_mod.build_record
    checked = []

    def both(fleet, *args, **kw):
        rec = built(fleet, *args, **kw)
        memo = fleet._record_memo
        fleet._record_memo = {}
        try:
            fresh = built(fleet, *args, **kw)
        finally:
            fleet._record_memo = memo
        assert rec.model_dump(mode="json") == fresh.model_dump(mode="json")
        checked.append(args[0])
        return rec

    monkeypatch.setattr(vah_mod, "build_record", both)
    monkeypatch.setattr(plus_mod, "build_record", both)
    res = run(RunConfig(robots=robots, seed=seed, category=category, method=method))
    assert res.status == "ok"
    assert len(checked) >= 2 and "initial" in checked


def test_by_standoff_is_the_inverse_of_dist_in_robot_order():
    from vah.sensing import visibility
    from vah.world import load_layout

    lay = load_layout(None, robots=4, seed=0)
    g = lay.grid
    vis = visibility(g, 2)
    free = [c for c in range(g.size) if not g.blocked[c]]
    U = frozenset(free[100:106])
    pos = [free[0], free[40], free[300], free[500]]
    for robots in ([0, 1, 2, 3], [3, 1]):
        so = standoffs(g, vis, U, U, pos, [], robots)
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
