"""Benchmark (issue 16): the cost gap of the LLM allocator against the exact allocation.

For each team size N it asks allocator 'llm' for the t = 0 allocation and prints its source
(llm: first answer valid; repaired; fallback: the exact allocation replaced it), the attempts,
the exact cost, the LLM allocation's cost and the gap. Cost = sum over robots of
d(start, pickup) + d(pickup, drop-off) on the true grid (BFS distances).

The endpoint is ``--llm-base-url`` / ``--llm-model`` (else VAH_LLM_BASE_URL / VAH_LLM_MODEL).
Without one, the script starts the local fake OpenAI-compatible server
(`vah.llm.fake_server`) answering with a GREEDY HEURISTIC, not a language model: each robot
in turn takes the nearest station with room (keeping every station's minimum reachable),
then the nearest free drop-off. ``--fake round-robin`` answers robot i -> station i mod S,
drop-off i instead, ignoring every distance (a careless answer that is still valid). Their
figures measure those heuristics and the plumbing (prompt, schema, validation, cost), not
any model: say so wherever they are quoted.

``--serve`` only runs that fake server and prints its base URL, for trying
``vah run --allocator llm --llm-base-url URL`` by hand (Ctrl-C stops it).

    .venv/bin/python benchmarks/bench_allocation.py [--robots 3,6,9,12] [--layout FILE]
        [--llm-base-url URL --llm-model NAME] [--fake greedy|round-robin] [--serve]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from vah.claims.llm_allocator import LLMAllocator
from vah.llm import LLMConfig
from vah.llm.fake_server import FakeChatServer, Reply
from vah.runner.scenario import get_layout


def greedy_answer(body: dict) -> Reply:
    """The fake server's 'model': a greedy allocation read off the prompt's input record."""
    text = body["messages"][1]["content"]
    rec = json.loads(text.split("\n", 1)[1])
    n, stations = rec["robots"], rec["stations"]
    to_st, to_dr = rec["start_to_station"], rec["station_to_dropoff"]
    load = [0] * len(stations)
    used: set[int] = set()
    out = []
    for i in range(n):
        left = n - i - 1  # robots after this one
        best = None
        for s, st in enumerate(stations):
            d = to_st[i][s]
            if d is None or load[s] >= st["max_robots"]:
                continue
            short = sum(
                max(0, o["min_robots"] - load[k] - (k == s)) for k, o in enumerate(stations)
            )
            if short > left:
                continue  # taking s would leave some station below its minimum
            if best is None or d < best[0]:
                best = (d, s)
        s = best[1] if best else 0
        load[s] += 1
        drops = [(d, j) for j, d in enumerate(to_dr[s]) if d is not None and j not in used]
        j = min(drops)[1] if drops else 0
        used.add(j)
        out.append({"robot": i, "station": s, "dropoff": j})
    return Reply.json(
        {"assignments": out, "reason": "greedy nearest station, then nearest drop-off"}
    )


def round_robin_answer(body: dict) -> Reply:
    """Robot i -> station i mod S, drop-off i: valid (the quotas hold) but blind to distances."""
    rec = json.loads(body["messages"][1]["content"].split("\n", 1)[1])
    ns = len(rec["stations"])
    rows = [{"robot": i, "station": i % ns, "dropoff": i} for i in range(rec["robots"])]
    return Reply.json({"assignments": rows, "reason": "round robin"})


FAKES = {"greedy": greedy_answer, "round-robin": round_robin_answer}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", default="3,6,9,12")
    ap.add_argument("--layout", default=None)
    ap.add_argument("--llm-base-url", default=None)
    ap.add_argument("--llm-model", default=None)
    ap.add_argument(
        "--fake", choices=sorted(FAKES), default="greedy", help="the fake server's answer policy"
    )
    ap.add_argument(
        "--serve", action="store_true", help="only run the fake server and print its URL"
    )
    args = ap.parse_args()
    if args.serve:
        srv = FakeChatServer(FAKES[args.fake], model=f"fake-{args.fake}")
        print(srv.start(), flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            srv.stop()
        return 0
    cfg = LLMConfig.from_env(base_url=args.llm_base_url, model=args.llm_model)
    srv = None
    if not cfg.base_url:
        srv = FakeChatServer(FAKES[args.fake], model=f"fake-{args.fake}")
        cfg = cfg.model_copy(
            update={"base_url": srv.start(), "model": f"fake-{args.fake}", "timeout": 30.0}
        )
        print(
            f"no endpoint configured: the local fake server answers with the {args.fake} "
            "heuristic (NOT a model)"
        )
    print(
        f"endpoint {cfg.base_url} model {cfg.model}; cost = sum of d(start, pickup) + d(pickup, "
        "drop-off)"
    )
    print(f"{'N':>4} {'source':>9} {'attempts':>8} {'exact':>7} {'llm':>7} {'gap':>6} {'gap %':>7}")
    try:
        allocator = LLMAllocator(cfg)
        for n in (int(x) for x in args.robots.split(",")):
            rec = allocator.allocate(get_layout(args.layout, n), n).record
            gap = rec.cost - rec.exact_cost
            print(
                f"{n:>4} {rec.source:>9} {rec.attempts:>8} {rec.exact_cost:>7} {rec.cost:>7} "
                f"{gap:>+6d} {100 * gap / max(rec.exact_cost, 1):>+6.1f}%"
            )
            if rec.why:
                print(f"     fallback: {rec.why[:200]}")
        print(
            f"calls {allocator.counters.calls}, attempts {allocator.counters.attempts}, invalid "
            f"answers {allocator.counters.invalid_answers}, fallbacks "
            f"{allocator.counters.fallbacks}, tokens {allocator.counters.total_tokens}"
        )
    finally:
        if srv is not None:
            srv.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
