"""The t = 0 allocation (issue 16): the pure validator, the exact and LLM allocators, and the wiring
through runs, the CLI and sweeps. Hostile model answers must be repaired or replaced, never run."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vah.claims.allocation import ALLOCATORS, exact_outcome, make_allocator, pinned_outcome
from vah.claims.llm_allocator import SYSTEM_PROMPT, LLMAllocator, allocation_record_input
from vah.cli import main
from vah.errors import ConfigError, RegistryError
from vah.llm import InvalidAnswer, LLMConfig, LLMConnectionError, ScriptedBackend
from vah.llm.fake_server import FakeChatServer, Reply
from vah.runner import RunConfig, run
from vah.trace import validate_trace
from vah.world import Grid, Layout, allocate, load_layout, parse_map
from vah.world.allocation_check import (
    MAX_PROBLEMS,
    allocation_cost,
    allocation_of,
    allocation_problems,
    choice_of,
    choice_problems,
    station_capacity,
)

LAY = load_layout(None, robots=12)
CFG = LLMConfig(model="scripted", max_attempts=3)


def answer(stations, drops, **extra) -> str:
    rows = [
        {"robot": i, "station": s, "dropoff": d}
        for i, (s, d) in enumerate(zip(stations, drops, strict=True))
    ]
    return json.dumps({"assignments": rows, "reason": "test", **extra})


def exact_choice(n: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    return choice_of(LAY, allocate(LAY, n))


def swapped(n: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The exact choice with robots 0 and 1's drop-offs exchanged: valid, and (here) costlier."""
    s, d = exact_choice(n)
    d = list(d)
    d[0], d[1] = d[1], d[0]
    return s, tuple(d)


# -- the pure validator ---------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 12, 20])
def test_exact_allocation_passes_the_rules(n):
    alloc = allocate(LAY, n)
    assert allocation_problems(LAY, alloc) == []
    s, d = choice_of(LAY, alloc)
    assert allocation_of(LAY, n, s, d) == alloc
    assert choice_problems(LAY, n, [(i, s[i], d[i]) for i in range(n)]) == []


def test_capacity_is_floor_and_ceil_of_n_over_three():
    assert station_capacity(12, 3) == (4, 4)
    assert station_capacity(4, 3) == (1, 2)
    assert station_capacity(2, 3) == (0, 1)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 20), data=st.data())
def test_random_quota_respecting_choices_are_valid_and_a_shared_dropoff_is_not(n, data):
    lo, hi = station_capacity(n, 3)
    extra = data.draw(st.permutations(range(3)))[: n - 3 * lo]  # which stations take one more
    slots = [s for s in range(3) for _ in range(lo + (s in extra))]
    stations = data.draw(st.permutations(slots))
    drops = data.draw(st.permutations(range(len(LAY.dropoffs))))[:n]
    assert choice_problems(LAY, n, [(i, stations[i], drops[i]) for i in range(n)]) == []
    if n >= 2:
        bad = list(drops)
        bad[1] = bad[0]
        probs = choice_problems(LAY, n, [(i, stations[i], bad[i]) for i in range(n)])
        assert any("each robot needs its own drop-off" in p for p in probs)


@pytest.mark.parametrize(
    "triples, needle",
    [
        ([(i, 0, i) for i in range(-1, 11)], "robot -1 does not exist"),
        ([(i, 0, i) for i in range(1, 13)], "robot 12 does not exist"),
        ([(0, 0, 0), (0, 1, 1)] + [(i, 1, i) for i in range(1, 12)], "robot 0 is assigned 2 times"),
        ([(i, 0, i) for i in range(11)], "1 robot(s) have no assignment: 11"),
        ([(i, 3 if i == 0 else i % 3, i) for i in range(12)], "station 3 does not exist"),
        ([(i, i % 3, 99 if i == 5 else i) for i in range(12)], "drop-off 99 does not exist"),
        ([(i, 0 if i < 6 else i % 3, i) for i in range(12)], "over its capacity of 4"),
        ([(i, i % 2, i) for i in range(12)], "station 2 serves 0 robots, fewer than 4"),
        ([(i, i % 3, 0) for i in range(12)], "each robot needs its own drop-off"),
        ([(10**30, 0, 0)], "does not exist"),
    ],
)
def test_hostile_choices_are_rejected_with_a_reason(triples, needle):
    probs = choice_problems(LAY, 12, triples)
    assert probs and any(needle in p for p in probs), probs


def test_a_huge_choice_gives_a_short_problem_list():
    probs = choice_problems(LAY, 12, [(i, 0, 0) for i in range(50_000)])
    assert len(probs) == MAX_PROBLEMS + 1 and probs[-1].startswith("... and ")


def small_layout() -> Layout:
    """Column x = 6 is walled off: drop-off 1 there is unreachable from every pickup."""
    text = "type octile\nheight 3\nwidth 7\nmap\n.....@.\n.....@.\n.....@.\n"
    grid: Grid = parse_map(text, "small.map")
    return Layout(
        grid,
        pickups=((1, 0),),
        dropoffs=((3, 2), (6, 1), (3, 0)),
        starts=((0, 0), (0, 2)),
        source="small.map",
    )


def test_unreachable_dropoff_is_rejected():
    lay = small_layout()
    probs = choice_problems(lay, 2, [(0, 0, 0), (1, 0, 1)])
    assert any("robot 1 cannot reach its drop-off (6, 1)" in p for p in probs), probs
    assert choice_problems(lay, 2, [(0, 0, 0), (1, 0, 2)]) == []


def test_cost_is_the_sum_of_both_legs():
    alloc = allocate(LAY, 6)
    g = LAY.grid
    want = sum(
        g.distances(j.pickup)[s] + g.distances(j.dropoff)[j.pickup]
        for s, j in zip(alloc.starts, alloc.jobs, strict=True)
    )
    assert allocation_cost(LAY, alloc) == want > 0


# -- the allocators -------------------------------------------------------------------------------


def test_registry_knows_both_and_suggests():
    assert ALLOCATORS.names() == ["exact", "llm"]
    with pytest.raises(RegistryError, match="did you mean 'exact'"):
        ALLOCATORS.spec("exakt")
    with pytest.raises(ConfigError, match="allocator 'llm' needs an endpoint"):
        make_allocator("llm")
    rec = make_allocator("exact").allocate(LAY, 12).record
    assert rec.source == "exact" and rec.cost == rec.exact_cost and rec.attempts == 0


def test_prompt_carries_stations_starts_and_distances():
    be = ScriptedBackend([answer(*exact_choice(6))])
    LLMAllocator(CFG, be).allocate(LAY, 6)
    req = be.requests[0]
    assert req.messages[0]["content"] == SYSTEM_PROMPT
    rec = json.loads(req.messages[1]["content"].split("\n", 1)[1])
    assert rec == allocation_record_input(LAY, 6)
    assert rec["robots"] == 6 and len(rec["stations"]) == 3 and len(rec["starts"]) == 6
    assert len(rec["start_to_station"]) == 6 and len(rec["station_to_dropoff"][0]) == len(
        LAY.dropoffs
    )
    assert rec["stations"][0]["min_robots"] == rec["stations"][0]["max_robots"] == 2
    assert req.response_format["json_schema"]["name"] == "mission_allocation"


def test_a_valid_answer_is_used_and_its_cost_compared():
    s, d = swapped(12)
    out = LLMAllocator(CFG, ScriptedBackend([answer(s, d)])).allocate(LAY, 12)
    assert out.record.source == "llm" and out.record.attempts == 1
    assert choice_of(LAY, out.alloc) == (s, d)
    assert out.record.cost == allocation_cost(LAY, out.alloc)
    assert out.record.exact_cost == allocation_cost(LAY, allocate(LAY, 12))
    assert out.record.cost != out.record.exact_cost


HOSTILE = [
    "I would send every robot to station 0.",  # no JSON
    '{"assignments": [{"robot": 0, "station": 0, "dropoff": 0}',  # broken JSON
    json.dumps(
        {"assignments": [{"robot": 0, "station": "near", "dropoff": 0}], "reason": ""}
    ),  # schema
    answer([0] * 12, list(range(12))),  # over capacity
    answer(*exact_choice(12))[:-1] + ', "extra": 1}',  # unknown field
    json.dumps(
        {
            "assignments": [{"robot": i % 12, "station": 0, "dropoff": 0} for i in range(20_000)],
            "reason": "huge",
        }
    ),
]


@pytest.mark.parametrize(
    "bad", HOSTILE, ids=["prose", "broken", "schema", "capacity", "extra-field", "huge"]
)
def test_a_hostile_answer_is_repaired(bad):
    s, d = exact_choice(12)
    be = ScriptedBackend([bad, answer(s, d)])
    out = LLMAllocator(CFG, be).allocate(LAY, 12)
    assert (
        out.record.source == "repaired"
        and out.record.attempts == 2
        and out.record.invalid_answers == 1
    )
    assert len(out.record.rejected) == 1 and 1 <= len(out.record.rejected[0]) <= MAX_PROBLEMS + 3
    assert "rejected because of these problems" in be.requests[1].messages[-1]["content"]
    assert allocation_problems(LAY, out.alloc) == []


def test_answers_that_never_validate_fall_back_to_the_exact_allocation_counted():
    al = LLMAllocator(CFG, ScriptedBackend(HOSTILE[:3]))
    out = al.allocate(LAY, 12)
    assert out.record.source == "fallback" and out.record.fallback
    assert out.alloc == allocate(LAY, 12) and out.record.cost == out.record.exact_cost
    assert (
        out.record.attempts == 3 and out.record.invalid_answers == 3 and al.counters.fallbacks == 1
    )
    assert out.record.why


def test_fail_mode_raises_instead_of_falling_back():
    cfg = CFG.model_copy(update={"on_invalid": "fail"})
    with pytest.raises(InvalidAnswer, match="no valid allocation in 3 attempt"):
        LLMAllocator(cfg, ScriptedBackend(HOSTILE[:3])).allocate(LAY, 12)
    with pytest.raises(LLMConnectionError):
        LLMAllocator(cfg, ScriptedBackend([LLMConnectionError("down")])).allocate(LAY, 12)


def test_a_transport_failure_falls_back_at_once():
    out = LLMAllocator(CFG, ScriptedBackend([LLMConnectionError("down")])).allocate(LAY, 12)
    assert (
        out.record.source == "fallback"
        and out.record.transport_errors == 1
        and out.record.attempts == 1
    )


def test_an_unreachable_answer_is_repaired_on_a_small_layout():
    lay = small_layout()
    be = ScriptedBackend([answer([0, 0], [0, 1]), answer([0, 0], [2, 0])])
    out = LLMAllocator(CFG, be).allocate(lay, 2)
    assert out.record.source == "repaired"
    assert any("cannot reach its drop-off" in p for p in out.record.rejected[0])
    assert choice_of(lay, out.alloc) == ((0, 0), (2, 0))


def test_over_http_against_the_fake_server():
    s, d = swapped(6)
    replies = [
        Reply.error(400, "bad request"),
        Reply.length(),
        Reply.ok("no"),
        Reply.json({"x": 1}),
    ]
    with FakeChatServer([Reply.empty(), Reply.ok(answer(s, d))]) as url:
        cfg = LLMConfig(base_url=url, model="fake", max_retries=0, timeout=10)
        out = LLMAllocator(cfg).allocate(LAY, 6)
    assert (
        out.record.source == "repaired"
        and choice_of(LAY, out.alloc) == (s, d)
        and out.record.tokens > 0
    )
    with FakeChatServer(replies) as url:
        cfg = LLMConfig(base_url=url, model="fake", max_retries=0, timeout=10)
        out = LLMAllocator(cfg).allocate(LAY, 6)
    # the 400 ends the loop
    assert out.record.source == "fallback" and out.record.transport_errors == 1


def test_a_pinned_allocation_is_checked_again():
    rec = exact_outcome(LAY, 6).record
    assert pinned_outcome(LAY, 6, rec).alloc == allocate(LAY, 6)
    bad = rec.model_copy(update={"dropoffs": (0,) * 6})
    with pytest.raises(ConfigError, match="pinned allocation is invalid"):
        pinned_outcome(LAY, 6, bad)
    with pytest.raises(ConfigError, match="6 robots, the run 5"):
        pinned_outcome(LAY, 5, rec)


# -- runs, CLI, sweeps ----------------------------------------------------------------------------


def test_exact_runs_carry_a_record_and_no_new_metrics():
    res = run(RunConfig(robots=6, seed=3, method="naive", category="low"))
    assert (
        res.trace["allocation"]["source"] == "exact"
        and res.trace["allocation"]["allocator"] == "exact"
    )
    assert not any(k.startswith("allocation_") for k in res.metrics)


def test_an_llm_allocation_is_what_the_run_executes():
    s, d = swapped(6)
    with FakeChatServer(default=Reply.ok(answer(s, d))) as url:
        cfg = RunConfig(
            robots=6,
            seed=3,
            method="vah",
            category="low",
            allocator="llm",
            llm=LLMConfig(base_url=url, model="fake", max_retries=0),
        )
        res = run(cfg)
    t = res.trace
    assert res.status == "ok" and validate_trace(t) == []
    assert [r["dropoff"] for r in t["robots"]] == [list(LAY.dropoffs[j]) for j in d]
    assert t["allocation"]["source"] == "llm"
    m = res.metrics
    assert (
        m["allocation_cost"] == t["allocation"]["cost"]
        and m["allocation_gap"] == m["allocation_cost"] - m["allocation_exact_cost"] != 0
    )
    assert m["allocation_fallback"] == 0


def test_vah_run_allocator_llm_reports_a_counted_fallback(tmp_path, capsys):
    tr = tmp_path / "t.json"
    with FakeChatServer(default=Reply.ok("every robot goes to station 0")) as url:
        code = main(
            [
                "run",
                "-n",
                "6",
                "-s",
                "1",
                "-m",
                "naive",
                "-c",
                "low",
                "--allocator",
                "llm",
                "--json",
                "--trace",
                str(tr),
                "--llm-base-url",
                url,
                "--llm-model",
                "fake",
            ]
        )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["allocation"]["source"] == "fallback" and data["allocation"]["attempts"] == 3
    assert data["metrics"]["allocation_fallback"] == 1 and data["metrics"]["allocation_gap"] == 0
    t = json.loads(tr.read_text())
    assert t["allocation"]["source"] == "fallback" and validate_trace(t) == []


def test_sweep_asks_once_per_n_pins_and_reports_the_gap(tmp_path):
    from vah.experiments import build_config, run_sweep
    from vah.report import write_report

    s, d = swapped(6)
    srv = FakeChatServer(default=Reply.ok(answer(s, d)))
    with srv as url:
        cfg = build_config(
            {
                "robots": (6, 3),
                "categories": ("low",),
                "methods": ("nominal", "naive"),
                "reps": 2,
                "workers": 1,
                "progress": False,
                "allocator": "llm",
                "llm_base_url": url,
                "llm_model": "fake",
                "max_attempts": 5,
            }
        )
        run_sweep(cfg, tmp_path)
        asked = len(srv.requests)
        run_sweep(cfg.model_copy(update={"reps": 3}), tmp_path, resume=True)
        assert len(srv.requests) == asked  # resuming reuses the stored allocation
    # N = 6 valid at once; N = 3 is answered with 6 robots: 3 attempts, then the fallback
    assert asked == 1 + 3
    text = write_report(tmp_path, figures_too=False)["report.md"].read_text()
    assert "## Allocation at t = 0" in text and "allocator `llm`" in text
    assert "| 6 | llm | 1 |" in text and "| 3 | fallback | 3 |" in text


def test_demo_and_experiment_know_the_option(capsys):
    assert main(["experiment", "--allocator", "exakt", "--no-progress", "--no-report"]) == 2
    assert "did you mean 'exact'" in capsys.readouterr().err
    assert main(["demo", "--allocator", "exakt"]) == 2


def test_record_then_replay_gives_the_same_allocation_without_a_server(tmp_path):
    s, d = swapped(6)
    cas = tmp_path / "alloc.jsonl"
    with FakeChatServer([Reply.ok("not json"), Reply.ok(answer(s, d))]) as url:
        cfg = LLMConfig(base_url=url, model="fake", max_retries=0, mode="record", cassette=cas)
        rec = LLMAllocator(cfg).allocate(LAY, 6).record
    replay = (
        LLMAllocator(LLMConfig(model="fake", mode="replay", cassette=cas)).allocate(LAY, 6).record
    )
    assert rec.source == replay.source == "repaired"
    assert (
        (replay.stations, replay.dropoffs, replay.rejected)
        == (rec.stations, rec.dropoffs, rec.rejected)
        == (s, d, rec.rejected)
    )


def test_every_method_runs_a_distance_blind_llm_allocation_validly():
    """Robot i -> station i mod 3, drop-off i: valid but far from the exact one; the oracle checks
    every trace."""
    from vah.runner import run_methods

    n = 6
    rr = answer([i % 3 for i in range(n)], list(range(n)))
    methods = ["nominal", "naive", "verify-min", "verify-all", "rule-vah", "vah"]
    with FakeChatServer(default=Reply.ok(rr)) as url:
        cfg = RunConfig(
            robots=n,
            seed=1,
            method="vah",
            category="mixed",
            allocator="llm",
            llm=LLMConfig(base_url=url, model="fake", max_retries=0),
        )
        _, results = run_methods(cfg, methods)
    for r in results:
        assert r.status == "ok" and validate_trace(r.trace) == [], r.config.method
        assert [x["dropoff"] for x in r.trace["robots"]] == [
            list(LAY.dropoffs[j]) for j in range(n)
        ]
        assert r.metrics["allocation_gap"] > 0


def test_fail_mode_on_the_command_line_is_one_line_exit_2(capsys):
    with FakeChatServer(default=Reply.ok("[]")) as url:
        code = main(
            [
                "run",
                "-n",
                "3",
                "--allocator",
                "llm",
                "--llm-base-url",
                url,
                "--llm-model",
                "fake",
                "--llm-on-invalid",
                "fail",
            ]
        )
    err = capsys.readouterr().err
    assert code == 2 and "no valid allocation in 3 attempt(s)" in err and "Traceback" not in err


_TRIPLE = st.tuples(st.integers(-2, 14), st.integers(-1, 4), st.integers(-1, 21))


@settings(max_examples=30, deadline=None)
@given(
    answers=st.lists(st.lists(_TRIPLE, max_size=16), min_size=3, max_size=3), n=st.integers(1, 12)
)
def test_whatever_the_model_answers_the_allocation_returned_is_valid(answers, n):
    """Invariant: a returned allocation always passes the rules; 'fallback' exactly when no answer
    did."""
    texts = [
        json.dumps(
            {
                "assignments": [{"robot": r, "station": s, "dropoff": d} for r, s, d in a],
                "reason": "",
            }
        )
        for a in answers
    ]
    out = LLMAllocator(CFG, ScriptedBackend(texts)).allocate(LAY, n)
    assert allocation_problems(LAY, out.alloc) == [] and len(out.alloc) == n
    any_valid = any(choice_problems(LAY, n, a) == [] for a in answers)
    assert (out.record.source == "fallback") == (not any_valid)
    if out.record.source == "fallback":
        assert out.alloc == allocate(LAY, n)
