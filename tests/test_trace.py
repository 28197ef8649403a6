"""The independent trace validator catches planted violations (hypothesis + hand-made)."""

from __future__ import annotations

import copy
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.errors import TraceError
from vah.runner import RunConfig, run
from vah.trace import check_trace, load_trace, validate_trace, write_trace


@pytest.fixture(scope="module")
def good():
    t = run(RunConfig(robots=6, seed=3, category="low", method="vah")).trace
    assert validate_trace(t) == []
    return t


def _kinds(t):
    return {v.kind for v in validate_trace(t)}


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_planted_vertex_conflicts_are_caught(good, data):
    t = copy.deepcopy(good)
    k = data.draw(st.integers(1, len(t["steps"]) - 1))
    i, j = data.draw(st.sampled_from([(a, b) for a in range(6) for b in range(6) if a != b]))
    t["steps"][k]["positions"][j] = list(t["steps"][k]["positions"][i])
    assert "vertex conflict" in _kinds(t)


def test_planted_swap_jump_wall_and_claim_entries(good):
    steps = good["steps"]
    # a swap: two robots that are 4-adjacent at some step exchange cells at the next
    for k in range(len(steps) - 1):
        pos = steps[k]["positions"]
        pair = [
            (a, b)
            for a in range(6)
            for b in range(a + 1, 6)
            if abs(pos[a][0] - pos[b][0]) + abs(pos[a][1] - pos[b][1]) == 1
        ]
        if pair:
            a, b = pair[0]
            t = copy.deepcopy(good)
            t["steps"][k + 1]["positions"][a], t["steps"][k + 1]["positions"][b] = (
                list(pos[b]),
                list(pos[a]),
            )
            assert "swap conflict" in _kinds(t)
            break
    else:
        pytest.fail("no adjacent robots to plant a swap")
    t = copy.deepcopy(good)
    x, y = t["steps"][5]["positions"][0]
    t["steps"][6]["positions"][0] = [x + 3, y]
    assert "jump" in _kinds(t)
    t = copy.deepcopy(good)
    t["steps"][4]["positions"][1] = list(t["blocked"][0])
    assert "wall" in _kinds(t)
    t = copy.deepcopy(good)
    th = t["t_H"]
    cell = t["steps"][th]["unresolved"][0]
    t["steps"][th + 1]["positions"][2] = list(cell)
    assert "claimed cell" in _kinds(t)
    t = copy.deepcopy(good)
    t["steps"][7]["t"] = 99
    assert "continuity" in _kinds(t)
    t = copy.deepcopy(good)
    first = next(k for k, s in enumerate(t["steps"]) if s["delivered"][0])
    t["steps"][first + 1]["delivered"][0] = False
    assert "job order" in _kinds(t)


def test_check_and_load_report_clearly(good, tmp_path):
    t = copy.deepcopy(good)
    t["steps"][3]["positions"][0] = list(t["blocked"][0])
    with pytest.raises(TraceError, match="fails validation"):
        check_trace(t)
    p = tmp_path / "t.json"
    write_trace(good, p)
    assert load_trace(p)["steps"] == good["steps"]
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(TraceError, match="bad.json: not JSON"):
        load_trace(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text('{"format": "x"}')
    with pytest.raises(TraceError, match="not a vah trace"):
        load_trace(tmp_path / "other.json")


@pytest.mark.parametrize(
    "inj,field",
    [
        ("x", "injections"),
        (["x"], "injections[0]"),
        ([{"t": "5"}], "injections[0]"),
        ([{"t": 5, "cells": [[0, 999]]}], "injections[0].cells[0]"),
    ],
)
def test_loader_rejects_malformed_injections(good, tmp_path, inj, field):
    """What the loader accepts, every reader (renderer, replay) draws: a malformed
    ``injections`` is one clear line naming the field (found by the trace fuzzer)."""
    t = copy.deepcopy(good)
    t["injections"] = inj
    p = tmp_path / "t.json"
    write_trace(t, p)
    with pytest.raises(TraceError, match=rf"field '{re.escape(field)}"):
        load_trace(p)
