"""`_sipp.Counts`, the reservation table's compiled count maps, against a dict."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah import native

_sipp = native.load("vah.planning._sipp")
pytestmark = pytest.mark.skipif(_sipp is None, reason="vah.planning._sipp is not built")

# few distinct keys (many collisions and deletions in one probe run), some of them huge
_keys = st.one_of(st.integers(0, 200), st.integers(0, 2**62).map(lambda k: k - k % 7))
_ops = st.lists(
    st.tuples(st.sampled_from(["set", "del", "bump", "get"]), _keys, st.integers(-3, 9)),
    max_size=600,
)


@settings(max_examples=200, deadline=None)
@given(_ops)
def test_counts_behave_as_a_dict_of_ints(ops):
    """Any sequence of insertions, updates and deletions (backward-shift deletion, growth)
    leaves the same contents as a dict; a copy is independent of its original."""
    c, d = _sipp.Counts(), {}
    snap = None
    for k, (op, key, v) in enumerate(ops):
        if op == "set":
            c[key] = v
            d[key] = v
        elif op == "del":
            if key in d:
                del c[key]
                del d[key]
                # the entries shifted back are all still found
                assert all(x in c and c[x] == y for x, y in d.items())
            else:
                with pytest.raises(KeyError):
                    del c[key]
        elif op == "bump":
            c[key] = c.get(key, 0) + 1
            d[key] = d.get(key, 0) + 1
        assert (key in c) == (key in d)
        assert c.get(key, "none") == d.get(key, "none")
        assert len(c) == len(d)
        if k == len(ops) // 2:
            snap, want = c.copy(), dict(d)
    assert c == d
    assert (c != d) is False  # ne too (the compiled comparison)
    assert dict(c.items()) == d and sorted(c.keys()) == sorted(d)
    assert sorted(c.values()) == sorted(d.values()) and sorted(c) == sorted(d)
    assert all(c[k] == v for k, v in d.items())
    if snap is not None:
        assert snap == want  # the later operations on c left it as it was


def test_counts_errors_name_what_is_wrong():
    c = _sipp.Counts()
    with pytest.raises(KeyError):
        c[5]
    with pytest.raises(TypeError, match="keys are ints"):
        c["a"] = 1
    with pytest.raises(OverflowError, match=">= 0"):
        c[-1] = 1
    assert -1 not in c and "a" not in c and c.get(-1) is None
    c[3] = 2
    assert c == {3: 2} and c != {3: 1} and repr(c) == "Counts({3: 2})"
    assert bool(c) and not bool(_sipp.Counts())


def test_the_compiled_loops_refuse_other_maps():
    """The table's compiled loops take a Counts or a dict and name anything else."""
    with pytest.raises(TypeError, match="reserve: edge must be a Counts or a dict"):
        _sipp.reserve_cells(_sipp.Counts(), [], _sipp.Times(1), [-1], 1, 0, (0,))


def test_counts_under_load_find_every_key_after_any_deletion():
    """Many keys at up to half load (long probe runs, keys sharing a home slot): after
    every deletion each remaining key is still found with its count."""
    import random

    rng = random.Random(1)
    c, d = _sipp.Counts(), {}
    for _ in range(20_000):
        k = rng.randrange(300) * 1_000_003
        if rng.random() < 0.6:
            c[k] = d[k] = rng.randrange(1, 5)
        elif k in d:
            del c[k], d[k]
        assert len(c) == len(d)
    for k in range(0, 300 * 1_000_003, 1_000_003):
        assert c.get(k) == d.get(k)


def test_times_read_as_the_python_tables_list_of_lists():
    """`_sipp.Times` (the compiled table's ``times``), filled by the table's compiled
    reserve / release, reads as the Python loops' list of sorted lists (None for none):
    indexing, iteration, ==, `between` and `bisect_right`; a copy is its own."""
    from vah.planning import ReservationTable, Trajectory

    tab = ReservationTable(6)
    assert type(tab.times) is _sipp.Times
    a, b = Trajectory(2, (0, 1, 1, 2)), Trajectory(0, (1, 1, 3))
    tab.reserve(a)
    tab.reserve(b)
    want = [[2], [0, 1, 3, 4], [5], [2], None, None]
    assert tab.times == want and list(tab.times) == want and len(tab.times) == 6
    assert [tab.times[c] for c in range(6)] == want
    assert tab.times.between(1, 1, 4) == [1, 3] and tab.times.between(4, 0, 9) == []
    assert tab.times_between(1, 1, 4) == [1, 3] and tab.times_upto(1, 3) == 3
    assert [tab.times.bisect_right(1, t) for t in (-1, 0, 2, 4, 9)] == [0, 1, 2, 4, 4]
    snap = tab.times.copy()
    tab.release(a)
    assert tab.times == [None, [0, 1], None, [2], None, None] and snap == want
    assert snap != tab.times and tab.last_vertex[1] == 1 and tab.last_vertex[2] == -1
    with pytest.raises(IndexError, match="out of range"):
        tab.times[6]
    with pytest.raises(KeyError, match="is not reserved"):
        tab.release(a)


@settings(max_examples=100, deadline=None)
@given(
    a=st.frozensets(st.integers(0, 400), max_size=80),
    b=st.frozensets(st.integers(0, 400), max_size=80),
    bound=st.integers(1, 200),
)
def test_differ_on_kept_cells_is_the_sets_difference(a, b, bound):
    """`_grid.cells32` (a walls set's cells as sorted int32 bytes, kept by `Grid`) and
    `_grid.differ` on two of them: |a ^ b|, or the bound if it is not below it -- the
    same as on the sets."""
    from array import array

    _grid = native.load("vah.world._grid")
    if _grid is None:
        pytest.skip("vah.world._grid is not built")
    ca, cb = _grid.cells32(a), _grid.cells32(b)
    assert ca == array("i", sorted(a)).tobytes()
    want = min(len(a ^ b), bound)
    assert _grid.differ(ca, cb, bound) == _grid.differ(a, b, bound) == want


@settings(max_examples=200, deadline=None)
@given(
    st.one_of(
        st.frozensets(st.integers(0, 3000), max_size=200),
        st.frozensets(st.integers(-(2**31), 2**31 - 1), max_size=50),
    )
)
def test_kept_cells_are_the_sorted_set_dense_or_sparse(cells):
    """`_grid.cells32` sorts through a bitmap when the ids are dense enough for one, else
    by qsort (negative or far apart ids): the same sorted int32 bytes either way."""
    from array import array

    _grid = native.load("vah.world._grid")
    if _grid is None:
        pytest.skip("vah.world._grid is not built")
    assert _grid.cells32(cells) == array("i", sorted(cells)).tobytes()
    assert _grid.cells32(set(cells)) == array("i", sorted(cells)).tobytes()
