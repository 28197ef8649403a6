"""The compiled JSON encoder of V's large records (`vah.verification._dump`) writes what
json.dumps (and pydantic, for the record's fields) writes, and refuses anything else."""

from __future__ import annotations

import json
from enum import IntEnum, StrEnum

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah import native
from vah.verification.record import RobotInfo, StandoffInfo, _robots_json, _standoffs_json
from vah.verification.roles import Role

_dump = native.load("vah.verification._dump")
pytestmark = pytest.mark.skipif(_dump is None, reason="vah.verification._dump is not built")

ints = st.integers(-(2**63), 2**63 - 1)
values = st.recursive(
    ints | st.none(),
    lambda kids: (
        st.lists(kids, max_size=5) | st.tuples(kids, kids) | st.dictionaries(ints, kids, max_size=5)
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(values)
def test_dumps_is_compact_json(v):
    assert _dump.dumps(v) == json.dumps(v, separators=(",", ":")).encode()


@pytest.mark.parametrize(
    "v",
    [
        1.5,
        "a",
        True,
        [1, False],
        {1: 2.0},
        {"1": 2},
        {True: 1},
        2**63,
        [-(2**63) - 1],
        {1: {2: "x"}},
    ],
)
def test_dumps_refuses_what_it_cannot_write_as_pydantic_does(v):
    assert _dump.dumps(v) is None


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.builds(
            dict,
            cell=st.tuples(st.integers(0, 400), st.integers(0, 400)),
            visible=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 400)), max_size=4),
            reach=st.dictionaries(st.integers(0, 2000), st.integers(0, 10**6), max_size=8),
            arrival=st.dictionaries(st.integers(0, 2000), st.integers(0, 10**6), max_size=8),
            detour=st.dictionaries(st.integers(0, 2000), st.integers(-5, 10**6), max_size=8),
            excess=st.dictionaries(st.integers(0, 2000), st.integers(0, 10**6), max_size=8),
            on_path=st.dictionaries(st.integers(0, 2000), st.integers(0, 10**6), max_size=8),
        ),
        max_size=5,
    )
)
def test_standoffs_json_is_pydantics(rows):
    """The stand-offs' JSON from the encoder: each stand-off's fields in order, the same
    bytes as the pydantic dump of the list (both validated and trusted instances)."""
    from pydantic import TypeAdapter

    made = [StandoffInfo.trusted(**r) for r in rows]
    want = TypeAdapter(list[StandoffInfo]).dump_json(made)
    assert _standoffs_json(made) == want
    assert _standoffs_json([StandoffInfo(**r) for r in rows]) == want
    other = [StandoffInfo.trusted(**dict(reversed(r.items()))) for r in rows]
    assert _standoffs_json(other) is None or not rows  # another field order: pydantic's


def test_standoffs_json_falls_back_on_other_values():
    s = StandoffInfo.trusted(
        cell=(1, 2), visible=[], reach={1: 2.5}, arrival={}, detour={}, excess={}, on_path={}
    )
    assert _standoffs_json([s]) is None


cells = st.tuples(st.integers(0, 400), st.integers(0, 400))
small = st.integers(-3, 10**6)
robot_rows = st.fixed_dictionaries(
    {
        "id": st.integers(0, 5000),
        "position": cells,
        "pickup": cells,
        "dropoff": cells,
        "carrying": st.booleans(),
        "delivered": st.booleans(),
        "role": st.none() | st.sampled_from(list(Role)) | st.sampled_from(["Verify", "Hold"]),
        "standoff": st.none() | cells,
        "watch": st.lists(cells, max_size=3),
        "trajectory": st.lists(cells, min_size=1, max_size=6),
        "K": st.none() | small,
        "blocked": st.booleans(),
        "blocked_by": st.lists(st.integers(0, 50), max_size=3),
        "adapt_cost": st.none() | small,
        "sees_first": st.none() | small,
        "detour_by": st.none() | small,
    }
)


@settings(max_examples=100, deadline=None)
@given(st.lists(robot_rows, max_size=6))
def test_robots_json_is_pydantics(rows):
    """The robots' JSON from the encoder (each trajectory given as JSON) is pydantic's
    for the same list of RobotInfo, StrEnum roles included."""
    from pydantic import TypeAdapter

    tjs = [json.dumps(r["trajectory"], separators=(",", ":")).encode() for r in rows]
    made = [RobotInfo.trusted(**{k: r[k] for k in RobotInfo.model_fields}) for r in rows]
    assert _robots_json(made, tjs) == TypeAdapter(list[RobotInfo]).dump_json(made)
    # pydantic writes an unvalidated model's fields in its dict's order: another order
    # is left to pydantic
    other = [RobotInfo.trusted(**dict(reversed(r.items()))) for r in rows]
    assert _robots_json(other, tjs) is None or not rows


@settings(max_examples=60, deadline=None)
@given(st.lists(robot_rows, min_size=1, max_size=5), st.data())
def test_robots_json_memo_gives_the_same_bytes(rows, data):
    """Record after record through one memo (`_rows_json`): rows kept (the same
    instance, its given JSON equal or new), changed, added or of another class give the
    bytes a call without the memo gives; a refused row leaves the memo usable."""
    made = [RobotInfo.trusted(**{k: r[k] for k in RobotInfo.model_fields}) for r in rows]
    tjs = [json.dumps(r["trajectory"], separators=(",", ":")).encode() for r in rows]
    memo: list = []
    for _ in range(4):
        assert _robots_json(made, tjs, memo) == _robots_json(made, tjs)
        j = data.draw(st.integers(0, len(made) - 1))
        what = data.draw(st.sampled_from(["new", "given", "same-bytes", "grow", "refused"]))
        if what == "new":  # another entry for robot j
            r = data.draw(robot_rows)
            made[j] = RobotInfo.trusted(**{k: r[k] for k in RobotInfo.model_fields})
            tjs[j] = json.dumps(r["trajectory"], separators=(",", ":")).encode()
        elif what == "given":  # the same entry, another trajectory JSON
            tjs[j] = b"[[9,9]]" if tjs[j] != b"[[9,9]]" else b"[[8,8]]"
        elif what == "same-bytes":  # equal bytes, another object
            tjs[j] = bytes(bytearray(tjs[j]))
        elif what == "grow":
            made.append(made[j])
            tjs.append(tjs[j])
        else:
            bad = made[j].__dict__ | {"carrying": 1}
            refused = [*made[:j], RobotInfo.trusted(**bad), *made[j + 1 :]]
            assert _robots_json(refused, tjs, memo) is None
            other = [*made[:j], StandoffInfo.model_construct(), *made[j + 1 :]]
            assert _robots_json(other, tjs, memo) is None  # not a RobotInfo
    assert _robots_json(made, tjs, memo) == _robots_json(made, tjs)


@pytest.mark.parametrize(
    ("field", "value"),
    [("carrying", 1), ("K", True), ("role", "Vérify"), ("role", 'a"b'), ("id", 1.0)],
)
def test_robots_json_refuses_values_pydantic_may_write_otherwise(field, value):
    row = {
        "id": 0, "position": (0, 0), "pickup": (1, 1), "dropoff": (2, 2), "carrying": False,
        "delivered": False, "role": None, "standoff": None, "watch": [], "trajectory": [(0, 0)],
        "K": None, "blocked": False, "blocked_by": [], "adapt_cost": None, "sees_first": None,
        "detour_by": None,
    }  # fmt: skip
    assert _robots_json([RobotInfo.trusted(**row)], [b"[[0,0]]"]) is not None
    row[field] = value
    assert _robots_json([RobotInfo.trusted(**row)], [b"[[0,0]]"]) is None


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 5),
    st.integers(0, 6),
    st.sampled_from(["int64", "int32"]),
    st.booleans(),
    st.data(),
)
def test_by_column_in_c_is_the_python_loop(nu, nr, dtype, transposed, data):
    """`standoffs.by_column` from the compiled loop equals the Python loop: robots in
    order, stand-offs without a marked pair absent, over strided (transposed) arrays."""
    import importlib

    import numpy as np

    so_mod = importlib.import_module("vah.verification.standoffs")  # (not the function)

    vals = np.array(
        data.draw(st.lists(st.integers(-5, 2**30), min_size=nu * nr, max_size=nu * nr)),
        dtype=dtype,
    ).reshape(nu, nr)
    ok = np.array(
        data.draw(st.lists(st.booleans(), min_size=nu * nr, max_size=nu * nr)), dtype=bool
    ).reshape(nu, nr)
    if transposed:  # the caller's views: a row per stand-off of a robot-major array
        vals, ok = np.ascontiguousarray(vals.T).T, np.ascontiguousarray(ok.T).T
    robots = data.draw(st.permutations(range(100, 100 + nr)))
    us = [7 * k + 3 for k in range(nu)]
    got = _dump.by_column(robots, us, vals, ok)
    old = so_mod._native
    so_mod._native = None
    try:
        want = so_mod.by_column(robots, us, vals, ok)
    finally:
        so_mod._native = old
    assert got == want
    assert [list(r) for r in got.values()] == [list(r) for r in want.values()]  # order
    assert list(got) == list(want)


def test_by_column_in_c_leaves_other_arrays_to_python():
    import numpy as np

    assert _dump.by_column([1], [2], np.zeros((1, 1)), np.ones((1, 1), dtype=bool)) is None
    assert _dump.by_column([1], [2], np.zeros((1, 1), dtype=np.int64), np.ones((1, 1))) is None
    assert (
        _dump.by_column([1, 2], [2], np.zeros((1, 1), dtype=np.int64), np.ones((1, 1), dtype=bool))
        is None
    )


# -- the trace file's writer: json.dumps(obj, separators=(",", ":"), sort_keys=True) --


class _Name(StrEnum):
    A = "Verify"


class _Num(IntEnum):
    X = 3


def _sorted_ref(v) -> str:
    return json.dumps(v, separators=(",", ":"), sort_keys=True)


scalars = (
    st.none()
    | st.booleans()
    | ints
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.sampled_from([_Name.A, _Num.X])
)
trace_values = st.recursive(
    scalars,
    lambda kids: (
        st.lists(kids, max_size=5)
        | st.tuples(kids, kids)
        | st.dictionaries(st.text(max_size=4), kids, max_size=5)
        | st.dictionaries(ints, kids, max_size=5)
    ),
    max_leaves=40,
)


@settings(max_examples=400, deadline=None)
@given(trace_values)
def test_sorted_json_is_the_trace_files_json(v):
    assert _dump.sorted_json(v) == _sorted_ref(v)


@pytest.mark.parametrize(
    "v",
    [
        'a"b\\c\n\t\r\b\f\x00\x1f\x7f é 中 \U0001f600',
        1e16,
        -0.0,
        5e-324,
        float("nan"),
        -float("inf"),
        {3: 1, 1: 2, 10: 3, -1: 4},
        {"10": [], "2": {}, "b": None},
        [_Name.A, _Num.X, True, False],
    ],
)
def test_sorted_json_writes_the_edge_values_as_json(v):
    assert _dump.sorted_json(v) == _sorted_ref(v)


class _List(list):
    pass


@pytest.mark.parametrize(
    "v", [2**64, {1: 2, "a": 3}, {True: 1}, {1.5: 2}, {None: 1}, [object()], {1}, _List([1])]
)
def test_sorted_json_declines_what_json_writes_otherwise(v):
    assert _dump.sorted_json(v) is None


def test_sorted_json_declines_deep_and_cyclic_values():
    deep: list = []
    for _ in range(300):
        deep = [deep]
    assert _dump.sorted_json(deep) is None
    cyc: list = []
    cyc.append(cyc)
    assert _dump.sorted_json(cyc) is None


def test_trace_dumps_falls_back_to_json(monkeypatch):
    from vah.trace import io

    trace = {"b": [1, 2.5, "x"], "a": {"2": None, "10": True}}
    assert io.dumps(trace) == _sorted_ref(trace)
    monkeypatch.setattr(io, "_native", None)
    assert io.dumps(trace) == _sorted_ref(trace)
    with pytest.raises(TypeError):
        io.dumps({"a": {1, 2}})
