"""The compiled JSON encoder of V's large records (`vah.verification._dump`) writes what
json.dumps (and pydantic, for the record's fields) writes, and refuses anything else."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah import native
from vah.verification.record import StandoffInfo, _standoffs_json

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
    assert b"".join(_standoffs_json(made)) == want
    assert b"".join(_standoffs_json([StandoffInfo(**r) for r in rows])) == want


def test_standoffs_json_falls_back_on_other_values():
    s = StandoffInfo.trusted(
        cell=(1, 2), visible=[], reach={1: 2.5}, arrival={}, detour={}, excess={}, on_path={}
    )
    assert _standoffs_json([s]) is None
