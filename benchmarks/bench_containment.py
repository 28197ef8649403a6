"""Containment ablation: CCR of VAH variants against Naive Replan, per condition.

Every variant runs on the same repetitions as `vah experiment` (same seeds and
attempts, same shared t_H and claim), so the row of the final variant equals the
sweep's VAH CCR. Prints, per variant, CCR per (category, N), its mean and minimum,
how many conditions reach the paper's value, VAH's coverage of I(q) = 1 clusters,
trace-validator and answer-validator problems, and per-role excess at N = 12.

    python benchmarks/bench_containment.py [--variants final,min-time,...]
        [--robots 3,6,9,12] [--categories low,high,mixed] [--reps 15] [--seed 0]
        [--layout NAME_OR_PATH] [--workers 2] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from collections import defaultdict

#: The paper's CCR for VAH ("Ours"), Table "Cascade containment ratio".
PAPER = {
    ("low", 3): 1.00,
    ("low", 6): 1.00,
    ("low", 9): 0.98,
    ("low", 12): 0.96,
    ("high", 3): -0.65,
    ("high", 6): 0.81,
    ("high", 9): 0.89,
    ("high", 12): 0.83,
    ("mixed", 3): 0.60,
    ("mixed", 6): 0.83,
    ("mixed", 9): 0.86,
    ("mixed", 12): 0.95,
}

#: One lever at a time, in the order the README's ablation table lists them.
VARIANTS: dict[str, dict] = {
    "min-time": {
        "verifier_name": "deterministic-min-time",
        "on_path": False,
        "keep_safe": False,
        "prefer_prefix": False,
        "adapt_slack": 0,
    },
    "detour": {
        "verifier_name": "deterministic-detour",
        "on_path": False,
        "keep_safe": False,
        "prefer_prefix": False,
        "adapt_slack": 0,
    },
    "excess": {
        "lazy": False,
        "on_path": False,
        "keep_safe": False,
        "prefer_prefix": False,
        "adapt_slack": 0,
    },
    "+on-path": {
        "lazy": False,
        "on_path": True,
        "keep_safe": False,
        "prefer_prefix": False,
        "adapt_slack": 0,
    },
    "+replans-kept": {
        "lazy": False,
        "on_path": True,
        "keep_safe": True,
        "prefer_prefix": False,
        "adapt_slack": 0,
    },
    "+late-detours": {"lazy": False, "adapt_slack": 0},
    "+lazy-adapt-4": {"adapt_slack": 4},
    "+lazy-adapt-8": {"adapt_slack": 8},
    "+lazy-adapt-16": {"adapt_slack": 16},
    "+lazy-adapt": {"lazy_on_path": False, "ghost": False, "lazy_replan": False},
    "+lazy-on-path": {"ghost": False, "lazy_replan": False},
    "+ghost": {"lazy_replan": False},
    "final": {},
}


def _claim_xy(sc, inj) -> list[tuple[int, int]]:
    return [sc.layout.grid.cell(c) for c in inj.claim]


def repetition(n: int, cat: str, rep: int, seed0: int, layout: str | None):
    """(scenario, Naive's config, injection) of one repetition, exactly as `vah experiment`
    draws it (same seeds and attempts, shared t_H and claim)."""
    from vah.errors import ClaimError, OperatorError
    from vah.experiments.seeds import repetition_seed
    from vah.runner import RunConfig
    from vah.runner.run import inject
    from vah.runner.scenario import get_layout, get_scenario

    sc = get_scenario(get_layout(layout, n, 0), n, 2)
    for attempt in range(100):
        seed = repetition_seed(seed0, n, cat, rep, attempt)
        cfg = RunConfig(
            robots=n, seed=seed, category=cat, method="naive", layout=layout, record_plans=False
        )
        try:
            return sc, cfg, inject(sc, cfg)
        except (ClaimError, OperatorError):
            continue
    raise RuntimeError(f"no injection for {(n, cat, rep)}")  # pragma: no cover


def _t_rule(rec: dict, ans: dict) -> dict:
    """What the one global T costs at the initial call, for ANY valid answer.

    ``T_min`` is a lower bound on T: every I(q) = 1 cluster needs a verifier at a
    stand-off that sees it whole (or, for a cluster no cell sees whole, one per cell),
    and no robot gets there faster than its BFS distance on F minus X_t and parked
    robots. A robot whose trusted plan meets X_t within T_min steps (K_i <= T_min)
    therefore cannot Hold under any valid answer: it must Verify or Adapt.
    ``meet``: robots with an undelivered job whose trusted plan meets X_t (K finite);
    ``cannot_hold``: those with K_i <= T_min; ``T``: the answer's own T."""
    reach = [
        ({tuple(c) for c in s_["visible"]}, min(s_["reach"].values()))
        for s_ in rec["standoffs"]
        if s_["reach"]
    ]
    t_min = 0
    for q in rec["clusters"]:
        if q["impact"] != 1:
            continue
        cells = {tuple(c) for c in q["unresolved"]}
        whole = [d for v, d in reach if cells <= v]
        if whole:
            m = min(whole)
        else:
            m = max((min((d for v, d in reach if c in v), default=0) for c in cells), default=0)
        t_min = max(t_min, m)
    robots = {r["id"]: r for r in rec["robots"]}
    ks = [r["K"] for r in robots.values() if not r["delivered"] and r["K"] is not None]
    so = {tuple(s_["cell"]): s_ for s_ in rec["standoffs"]}
    t = 0
    for a_ in ans["assignments"]:
        if a_["role"] == "Verify":
            s_ = so[tuple(a_["standoff"])]
            r = str(a_["robot"]) if str(a_["robot"]) in s_["reach"] else a_["robot"]
            for key in ("on_path", "arrival", "reach"):
                if r in s_[key]:
                    t = max(t, s_[key][r])
                    break
    return {
        "meet": len(ks),
        "cannot_hold": sum(1 for k in ks if k <= t_min),
        "T_min": t_min,
        "T": t,
    }


def _one(args: tuple) -> dict:
    n, cat, rep, seed0, variants, layout = args
    from vah.runner.run import add_excess, run_method
    from vah.trace import validate_trace

    sc, cfg, inj = repetition(n, cat, rep, seed0, layout)
    seed = cfg.seed
    out = {"key": (cat, n, rep), "seed": seed, "runs": {}}
    naive = run_method(sc, cfg, inj)
    add_excess(naive, sc, inj)
    out["naive"] = naive.metrics["excess"]
    # the oracle bound: on its trusted plan (Nominal, which ignores the claim), does any
    # robot ever enter a claimed cell nobody has observed yet?
    nom = run_method(sc, cfg.model_copy(update={"method": "nominal"}), inj).trace["steps"]
    claimed = set(_claim_xy(sc, inj))
    unseen = 0
    for t in range(inj.t_H + 1, len(nom)):
        before = {tuple(c) for c in nom[t - 1]["unresolved"]}
        unseen += sum(1 for p in nom[t]["positions"] if tuple(p) in claimed and tuple(p) in before)
    out["unseen_entries"] = unseen
    impact = [q for q in inj.clusters if q.impact == 1]
    for name in variants:
        kw = dict(VARIANTS[name])
        if not kw.pop("lazy", True):
            from vah.verification import DeterministicVerifier

            kw["verifier"] = DeterministicVerifier(lazy=False)
        # the module goes through the config (run_method fills verifier_name from it)
        c = cfg.model_copy(
            update={"method": "vah", "verifier": kw.pop("verifier_name", "deterministic")}
        )
        t0 = time.process_time()
        res = run_method(sc, c, inj, **kw)
        add_excess(res, sc, inj)
        cpu = time.process_time() - t0
        tr = res.trace
        problems = validate_trace(tr)
        bad_answers = sum(1 for k in tr.get("verifier_calls", []) if not k["valid"])
        # coverage of I(q) = 1 clusters at the end of the run
        left = {tuple(c) for c in tr["steps"][-1]["unresolved"]}
        g = sc.layout.grid
        cov1 = sum(1 for q in impact if not ({g.cell(x) for x in q.cells} & left))
        # per-role excess: role at t_H (after the initial call)
        roles = tr["steps"][inj.t_H]["roles"] or []
        per_role: dict[str, int] = defaultdict(int)
        moves = res.metrics.get("moves")
        if moves is not None:
            for i, (a, b) in enumerate(zip(moves, tr["nominal_moves"], strict=True)):
                per_role[str(roles[i] if i < len(roles) else None)] += max(0, a - b)
        # why: the initial call's consequential clusters, how many are split (no stand-off
        # sees them whole), how many some robot sees whole on its way, how many got one
        first = tr["verifier_calls"][0] if tr.get("verifier_calls") else None
        why = {"q1": 0, "split": 0, "onpath_possible": 0, "onpath_used": 0}
        if first is not None:
            rec, ans = first["input"], first["answer"]
            vis = {
                tuple(s_["cell"]): ({tuple(c) for c in s_["visible"]}, set(map(int, s_["on_path"])))
                for s_ in rec["standoffs"]
            }
            for q in rec["clusters"]:
                if q["impact"] != 1:
                    continue
                cells = {tuple(c) for c in q["unresolved"]}
                why["q1"] += 1
                why["split"] += q["id"] in ans["split_clusters"]
                why["onpath_possible"] += any(cells <= v and op for v, op in vis.values())
            for a_ in ans["assignments"]:
                if (
                    a_["role"] == "Verify"
                    and a_["robot"] in vis.get(tuple(a_["standoff"]), (set(), set()))[1]
                ):
                    why["onpath_used"] += 1
            why.update(_t_rule(rec, ans))
        out["runs"][name] = {
            "why": why,
            "status": res.status,
            "excess": res.metrics.get("excess"),
            "coverage": res.metrics.get("coverage"),
            "impact_clusters": len(impact),
            "impact_covered": cov1,
            "problems": [str(p) for p in problems][:3],
            "bad_answers": bad_answers,
            "per_role": dict(per_role),
            "cpu": cpu,
            "error": res.error,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--variants", default="final")
    ap.add_argument("--robots", default="3,6,9,12")
    ap.add_argument("--categories", default="low,high,mixed")
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--layout", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--markdown", action="store_true", help="print the CCR table as Markdown")
    ap.add_argument("--json", default=None, help="write every run's record to this file")
    a = ap.parse_args()
    variants = [v.strip() for v in a.variants.split(",") if v.strip()]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
    robots = [int(x) for x in a.robots.split(",")]
    cats = [c.strip() for c in a.categories.split(",")]
    jobs = [
        (n, c, r, a.seed, variants, a.layout) for c in cats for n in robots for r in range(a.reps)
    ]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(a.workers) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    wall = time.perf_counter() - t0
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f)
    conds = [(c, n) for c in cats for n in robots]
    print(
        f"{len(jobs)} repetitions x {len(variants)} variant(s) in {wall:.1f} s wall "
        f"(layout {a.layout or 'warehouse-48x28'})"
    )
    table: dict[str, dict] = {}
    for v in variants:
        ccrs = {}
        for cond in conds:
            rs = [r for r in rows if r["key"][:2] == cond]
            dn = [r["naive"] for r in rs]
            dm = [r["runs"][v]["excess"] for r in rs]
            if any(x is None for x in dn + dm) or sum(dn) == 0:
                ccrs[cond] = None
            else:
                ccrs[cond] = 1 - sum(dm) / sum(dn)
        table[v] = ccrs
        vals = [x for x in ccrs.values() if x is not None]
        reach = sum(
            1
            for cond, x in ccrs.items()
            if x is not None and cond in PAPER and x >= PAPER[cond] - 1e-9
        )
        runs = [r["runs"][v] for r in rows]
        cov1 = sum(x["impact_covered"] for x in runs) / max(
            1, sum(x["impact_clusters"] for x in runs)
        )
        probs = sum(1 for x in runs if x["problems"])
        bad = sum(x["bad_answers"] for x in runs)
        failed = [
            (r["key"], r["seed"], r["runs"][v]["error"])
            for r in rows
            if r["runs"][v]["status"] != "ok"
        ]
        cpu = sum(x["cpu"] for x in runs)
        print(
            f"\n[{v}] mean CCR {sum(vals) / len(vals):.3f}, min {min(vals):.2f}, >= paper in "
            f"{reach}/{len(conds)}; I(q)=1 coverage {cov1:.4f}; runs with trace violations "
            f"{probs}; invalid V answers {bad}; not ok {len(failed)}; VAH CPU {cpu:.1f} s"
        )
        for c in cats:
            print(
                f"  {c:6s} "
                + "  ".join(
                    f"N={n}: {ccrs[(c, n)]:6.2f}" if ccrs[(c, n)] is not None else f"N={n}:    -  "
                    for n in robots
                )
            )
        for f in failed[:5]:
            print("   not ok:", f)
        for r in rows:
            if r["runs"][v]["problems"]:
                print("   violation:", r["key"], r["seed"], r["runs"][v]["problems"][:2])
                break
        big = max(robots)
        for c in cats:
            pr: dict[str, int] = defaultdict(int)
            for r in rows:
                if r["key"][:2] == (c, big):
                    for role, x in r["runs"][v]["per_role"].items():
                        pr[role] += x
            tot = sum(pr.values()) or 1
            print(
                f"  per-role excess at N={big} {c}: "
                + ", ".join(f"{k} {x} ({100 * x / tot:.0f}%)" for k, x in sorted(pr.items()))
            )
    why_rows: list[str] = []
    if "final" in variants:
        print(
            "\nwhy (final): per condition, the initial call's I(q)=1 clusters, the share split "
            "(no stand-off sees them whole), the share some robot sees whole on its way, "
            "verifiers used on their way; excess by role and Naive's"
        )
        print(
            f"  {'cond':10s} {'q1':>4s} {'split':>6s} {'on-way':>7s} {'used':>5s} {'Verify':>7s} "
            f"{'Adapt':>6s} {'naive':>6s} {'meet':>5s} {'no-Hold':>8s} {'T_min':>6s} {'T':>5s}"
        )
        for cond in conds:
            rs = [r for r in rows if r["key"][:2] == cond]
            w = defaultdict(int)
            for r in rs:
                for k, x in r["runs"]["final"]["why"].items():
                    w[k] += x
            pr = defaultdict(int)
            for r in rs:
                for role, x in r["runs"]["final"]["per_role"].items():
                    pr[role] += x
            q1 = max(1, w["q1"])
            why_rows.append(
                f"| {cond[0].capitalize()} {cond[1]} | {w['q1']} | {100 * w['split'] / q1:.0f}% | "
                f"{100 * w['onpath_possible'] / q1:.0f}% | {w['onpath_used']} | {pr['Verify']} | "
                f"{pr['Adapt']} | {sum(r['naive'] for r in rs)} | {w['meet']} | "
                f"{w['cannot_hold']} | {w['T_min'] / len(rs):.1f} | {w['T'] / len(rs):.1f} |"
            )
            print(
                f"  {cond[0]:6s}{cond[1]:>4d} {w['q1']:4d} {100 * w['split'] / q1:5.0f}% "
                f"{100 * w['onpath_possible'] / q1:6.0f}% {w['onpath_used']:5d} {pr['Verify']:7d} "
                f"{pr['Adapt']:6d} {sum(r['naive'] for r in rs):6d} {w['meet']:5d} "
                f"{w['cannot_hold']:8d} {w['T_min'] / len(rs):6.1f} {w['T'] / len(rs):5.1f}"
            )
    bad = sum(1 for r in rows if r["unseen_entries"])
    print(
        f"\noracle bound: in {len(rows) - bad} of {len(rows)} repetitions no robot on its trusted "
        "plan ever enters a claimed cell before it is observed (rho = 2 sees it first): holding "
        "every trusted plan would cost 0 excess"
    )
    if a.markdown:
        print("\n| variant | " + " | ".join(f"{c} {n}" for c, n in conds) + " | mean |")
        print("| --- |" + " :---: |" * (len(conds) + 1))
        for v, ccrs in table.items():
            vals = [x for x in ccrs.values() if x is not None]
            print(
                f"| {v} | "
                + " | ".join("-" if ccrs[k] is None else f"{ccrs[k]:.2f}" for k in conds)
                + f" | {sum(vals) / len(vals):.2f} |"
            )
        print(
            "| paper | "
            + " | ".join(f"{PAPER[k]:.2f}" if k in PAPER else "-" for k in conds)
            + " | 0.76 |"
        )
        if why_rows:
            print(
                "\n| condition | I(q)=1 clusters | split | seen whole on someone's way | "
                "verifiers used on their way | Verify excess | Adapt excess | Naive's excess | "
                "meet | no Hold | T_min | T |"
            )
            print("| --- |" + " ---: |" * 11)
            print("\n".join(why_rows))


if __name__ == "__main__":
    main()
