"""An independent checker of executed traces: the oracle of every simulation test.

It reads only the trace (never the planner or the engine) and checks continuity,
4-connected moves or waits, no blocked cell, no vertex or swap conflict, jobs
done in order (pickup before delivery, delivery only on the own drop-off, never
undone), and, for every method but Nominal, that no robot enters a cell that was
unresolved after the previous step's scans (SPEC.md / Execution and the safety guard).
Oracle, which knows the claim's truth, is exempt from that rule like Nominal. With
partly true claims (``real``) no robot of any method stands on a real
obstacle at or after t_H, and every real cell is a claimed cell. With repeated
claims (``injections``) a later claim's real cells count from its own step
on, its cells are claimed cells too, and the claims are listed in time order with
``t_H`` the first.
"""

from __future__ import annotations

from dataclasses import dataclass

from vah.errors import TraceError


@dataclass(frozen=True)
class Violation:
    t: int
    robot: int | None
    kind: str
    detail: str

    def __str__(self) -> str:
        who = f"robot {self.robot}" if self.robot is not None else "fleet"
        return f"t={self.t} {who}: {self.kind}: {self.detail}"


def validate_trace(trace: dict) -> list[Violation]:
    """All violations of the trace, in time order (empty when it is valid)."""
    out: list[Violation] = []
    w, h = trace["width"], trace["height"]
    blocked = {tuple(c) for c in trace["blocked"]}
    robots = trace["robots"]
    n = len(robots)
    steps = trace["steps"]
    guard_claims = trace.get("method") not in ("nominal", "oracle")
    if not steps:
        return [Violation(0, None, "empty", "no steps")]
    t_h = trace.get("t_H")
    claim = {tuple(c) for c in trace.get("claim") or []}
    real_from: dict[tuple, int] = {tuple(c): t_h or 0 for c in trace.get("real") or []}
    if real_from and not set(real_from) <= claim:
        out.append(Violation(t_h or 0, None, "real cell", "a real cell is not a claimed cell"))
    injections = trace.get("injections") or []
    if injections and (
        injections[0]["t"] != t_h or {tuple(c) for c in injections[0]["cells"]} != claim
    ):
        out.append(
            Violation(t_h or 0, None, "injections", "the first injection is not the claim at t_H")
        )
    last = None
    for inj in injections[1:]:
        t_k = inj["t"]
        if last is not None and t_k <= last or t_h is None or t_k <= t_h:
            out.append(Violation(t_k, None, "injections", "claims are not in time order after t_H"))
        last = t_k
        cells = {tuple(c) for c in inj["cells"]}
        if not {tuple(c) for c in inj["real"]} <= cells:
            out.append(Violation(t_k, None, "real cell", "a real cell is not a cell of its claim"))
        for c in inj["real"]:
            real_from.setdefault(tuple(c), t_k)
    real = set(real_from)
    for k, s in enumerate(steps):
        if s["t"] != k:
            out.append(Violation(s["t"], None, "continuity", f"step {k} has t={s['t']}"))
        if len(s["positions"]) != n:
            out.append(Violation(s["t"], None, "shape", "positions do not match the robots"))
            return out
    prev = None
    for s in steps:
        t = s["t"]
        pos = [tuple(p) for p in s["positions"]]
        for i, p in enumerate(pos):
            if not (0 <= p[0] < w and 0 <= p[1] < h):
                out.append(Violation(t, i, "outside", f"{p} outside the grid"))
            elif p in blocked:
                out.append(Violation(t, i, "wall", f"on blocked cell {p}"))
            elif real and p in real_from and t >= real_from[p]:
                out.append(Violation(t, i, "real obstacle", f"on real claimed cell {p}"))
        seen: dict[tuple, int] = {}
        for i, p in enumerate(pos):
            if p in seen:
                out.append(Violation(t, i, "vertex conflict", f"shares {p} with robot {seen[p]}"))
            seen[p] = i
        if prev is not None:
            ppos = [tuple(p) for p in prev["positions"]]
            unresolved = {tuple(c) for c in prev.get("unresolved", [])}
            for i in range(n):
                a, b = ppos[i], pos[i]
                if abs(a[0] - b[0]) + abs(a[1] - b[1]) > 1:
                    out.append(Violation(t, i, "jump", f"{a} -> {b} is not a 4-connected move"))
                if guard_claims and a != b and b in unresolved:
                    out.append(
                        Violation(t, i, "claimed cell", f"entered unresolved claimed cell {b}")
                    )
            where = {p: i for i, p in enumerate(ppos)}
            for i in range(n):
                j = where.get(pos[i])
                if j is not None and j != i and pos[j] == ppos[i] and i < j:
                    out.append(
                        Violation(
                            t, i, "swap conflict", f"swaps {ppos[i]} <-> {pos[i]} with robot {j}"
                        )
                    )
            for i, r in enumerate(robots):
                if prev["carrying"][i] and not s["carrying"][i]:
                    out.append(Violation(t, i, "job order", "dropped its resource"))
                if prev["delivered"][i] and not s["delivered"][i]:
                    out.append(Violation(t, i, "job order", "delivery undone"))
                if (
                    s["carrying"][i]
                    and not prev["carrying"][i]
                    and list(pos[i]) != list(r["pickup"])
                ):
                    out.append(
                        Violation(t, i, "job order", f"picked up at {pos[i]}, not at its pickup")
                    )
                if s["delivered"][i] and not prev["delivered"][i]:
                    if list(pos[i]) != list(r["dropoff"]):
                        out.append(
                            Violation(
                                t, i, "job order", f"delivered at {pos[i]}, not at its drop-off"
                            )
                        )
                    if not s["carrying"][i]:
                        out.append(Violation(t, i, "job order", "delivered without its resource"))
        else:
            for i, r in enumerate(robots):
                if (s["delivered"][i] or s["carrying"][i]) and (
                    list(pos[i]) != list(r["start"]) or s["delivered"][i]
                ):
                    out.append(Violation(t, i, "job order", "starts carrying or delivered"))
                if list(pos[i]) != list(r["start"]):
                    out.append(Violation(t, i, "start", f"starts at {pos[i]}, not {r['start']}"))
        prev = s
    return out


def check_trace(trace: dict) -> None:
    """Raise `TraceError` listing the first violations, if any."""
    v = validate_trace(trace)
    if v:
        head = "; ".join(str(x) for x in v[:5])
        raise TraceError(f"trace fails validation ({len(v)} violation(s)): {head}")
