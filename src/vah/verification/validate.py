"""Validation of any answer of V against the rules of Methodology / Verify-Adapt-Hold
Assignment and Event-Driven Role Updates. An answer with any violation is never executed.

Codes: unknown_robot, duplicate_robot, missing_robot, rest_outside_close,
idle_dispatched, missing_standoff, unexpected_standoff, unknown_standoff,
unreachable_standoff, duplicate_standoff, excluded_standoff, empty_watch,
watch_not_unresolved, invisible_watch, deferred_cluster, missing_dedicated_verifier,
false_split, hold_timing, adapt_timing, hold_unwatched, e1_not_adapt,
close_overassigned, close_no_verifier, job_robot_rest.
"""

from __future__ import annotations

from dataclasses import dataclass

from vah.verification.record import VAnswer, VInput
from vah.verification.roles import ROLE, Role


@dataclass(frozen=True)
class Violation:
    code: str
    robot: int | None
    detail: str

    def __str__(self) -> str:
        who = f"robot {self.robot}: " if self.robot is not None else ""
        return f"[{self.code}] {who}{self.detail}"

    def as_dict(self) -> dict:
        return {"code": self.code, "robot": self.robot, "detail": self.detail}


def travel_time(record: VInput, answer: VAnswer) -> int:
    """T: the longest travel to a stand-off among the selected inspectors (0 if none)."""
    so = {tuple(s.cell): s for s in record.standoffs}
    T = 0
    for a in answer.assignments:
        if ROLE[a.role] == Role.VERIFY and a.standoff is not None:
            s = so.get(tuple(a.standoff))
            if s is not None and a.robot in s.reach:
                T = max(T, s.travel(a.robot))
    return T


def validate(record: VInput, answer: VAnswer) -> list[Violation]:
    v: list[Violation] = []
    upd = set(record.update)
    robots = {r.id: r for r in record.robots}
    unresolved = {tuple(c) for q in record.clusters for c in q.unresolved}
    so = {tuple(s.cell): s for s in record.standoffs}
    close = record.event == "E3"
    seen: set[int] = set()
    for a in answer.assignments:
        if a.robot not in upd:
            v.append(Violation("unknown_robot", a.robot, "not among the robots to update"))
            continue
        if a.robot in seen:
            v.append(Violation("duplicate_robot", a.robot, "assigned twice"))
        seen.add(a.robot)
    for missing in sorted(upd - seen):
        v.append(Violation("missing_robot", missing, "no assignment returned"))
    used = {tuple(c) for c in record.busy_standoffs}
    excluded = {tuple(c) for c in record.exclude}
    watched: set[tuple] = set()
    verifiers = []
    for a in answer.assignments:
        if a.robot not in upd:
            continue
        r = robots[a.robot]
        if ROLE[a.role] == Role.REST and not close:
            v.append(
                Violation(
                    "rest_outside_close", a.robot, "Rest is available only at the close event"
                )
            )
        if ROLE[a.role] == Role.REST and not r.delivered:
            v.append(
                Violation("job_robot_rest", a.robot, "a robot with an undelivered job cannot Rest")
            )
        if ROLE[a.role] != Role.VERIFY:
            if a.standoff is not None or a.watch:
                v.append(
                    Violation(
                        "unexpected_standoff", a.robot, f"{a.role} takes no stand-off or watch set"
                    )
                )
            continue
        # a retry may re-route an idle robot the close event already sent (it is Verify now)
        if r.delivered and not close and not (record.event == "retry" and r.role == Role.VERIFY):
            v.append(
                Violation(
                    "idle_dispatched", a.robot, "idle robots are dispatched only at the close event"
                )
            )
        if a.standoff is None:
            v.append(Violation("missing_standoff", a.robot, "Verify needs a stand-off"))
            continue
        u = tuple(a.standoff)
        s = so.get(u)
        if s is None:
            v.append(
                Violation("unknown_standoff", a.robot, f"{list(u)} is not a candidate stand-off")
            )
            continue
        if a.robot not in s.reach:
            v.append(
                Violation(
                    "unreachable_standoff",
                    a.robot,
                    f"stand-off {list(u)} is not reachable by this robot",
                )
            )
        if u in used:
            v.append(
                Violation("duplicate_standoff", a.robot, f"stand-off {list(u)} is already taken")
            )
        if u in excluded:
            v.append(Violation("excluded_standoff", a.robot, f"stand-off {list(u)} failed to plan"))
        used.add(u)
        if not a.watch:
            v.append(Violation("empty_watch", a.robot, "Verify needs a non-empty watch set"))
        vis = {tuple(c) for c in s.visible}
        for w in a.watch:
            c = tuple(w)
            if c not in unresolved:
                v.append(
                    Violation(
                        "watch_not_unresolved", a.robot, f"watch cell {list(c)} is not in X_t"
                    )
                )
            elif c not in vis:
                v.append(
                    Violation(
                        "invisible_watch",
                        a.robot,
                        f"watch cell {list(c)} is not visible from {list(u)}",
                    )
                )
        watched.update(tuple(c) for c in a.watch)
        verifiers.append(a)
    if record.event == "initial":
        _initial_rules(record, answer, verifiers, watched, v)
    elif record.event == "E1":
        for a in answer.assignments:
            if a.robot in upd and ROLE[a.role] != Role.ADAPT:
                v.append(
                    Violation(
                        "e1_not_adapt", a.robot, "a verifier whose watch resolved resumes as Adapt"
                    )
                )
    elif close:
        _close_rules(record, verifiers, v)
    return v


def _visible(s, seen: dict[tuple, set]) -> set:
    """A stand-off's visible cells as a set of (x, y), made once per record (``seen``)."""
    key = tuple(s.cell)
    got = seen.get(key)
    if got is None:
        got = seen[key] = {tuple(c) for c in s.visible}
    return got


def _initial_rules(
    record: VInput, answer: VAnswer, verifiers, watched: set, v: list[Violation]
) -> None:
    robots = {r.id: r for r in record.robots}
    so = {tuple(s.cell): s for s in record.standoffs}
    split = set(answer.split_clusters)
    verifying = {a.robot for a in verifiers}
    upd = set(record.update)
    free = {r.id for r in record.robots if r.id in upd and not r.delivered} - verifying
    used = {tuple(a.standoff) for a in verifiers if a.standoff is not None} | {
        tuple(c) for c in record.busy_standoffs
    }
    used |= {tuple(c) for c in record.exclude}
    seen: dict[tuple, set] = {}  # a stand-off's visible cells, made once for every cluster
    for q in record.clusters:
        cells = {tuple(c) for c in q.unresolved}
        if q.impact == 0:
            for a in verifiers:
                if cells & {tuple(c) for c in a.watch}:
                    v.append(
                        Violation(
                            "deferred_cluster",
                            a.robot,
                            f"cluster {q.id} has I(q)=0: deferred to the close event",
                        )
                    )
            continue
        reach = [s for s in so.values() if s.reach and cells & _visible(s, seen)]
        whole = [s for s in reach if cells <= _visible(s, seen)]
        if q.id in split and whole:
            v.append(
                Violation(
                    "false_split",
                    None,
                    f"cluster {q.id}: stand-off {list(whole[0].cell)} sees it whole",
                )
            )
            continue
        if any(cells <= {tuple(c) for c in a.watch} for a in verifiers):
            continue
        # the answer leaves the cluster open although a free robot could still take an
        # unused stand-off that sees it whole (or, when split, one of its unwatched cells)
        if q.id in split:
            left = cells - watched
            helps = [s for s in reach if tuple(s.cell) not in used and left & _visible(s, seen)]
            if left and any(r in free for s in helps for r in s.reach):
                v.append(
                    Violation(
                        "missing_dedicated_verifier",
                        None,
                        f"cluster {q.id}: split verifiers leave cells unwatched",
                    )
                )
            continue
        if any(r in free for s in whole if tuple(s.cell) not in used for r in s.reach):
            v.append(
                Violation(
                    "missing_dedicated_verifier",
                    None,
                    f"cluster {q.id} (I(q)=1) has no dedicated verifier",
                )
            )
    T = travel_time(record, answer)
    for a in answer.assignments:
        if a.robot not in robots or a.role not in (Role.HOLD, Role.ADAPT):
            continue
        r = robots[a.robot]
        if r.delivered:
            continue
        K = r.K
        if ROLE[a.role] == Role.HOLD:
            if K is not None and K <= T:
                v.append(
                    Violation(
                        "hold_timing", a.robot, f"Hold needs K_i > T, but K_i = {K} and T = {T}"
                    )
                )
            elif K is not None and tuple(r.trajectory[K]) not in watched:
                v.append(
                    Violation(
                        "hold_unwatched",
                        a.robot,
                        f"Hold with finite K_i needs {list(r.trajectory[K])} assigned for "
                        "inspection",
                    )
                )
        elif K is None or (K > T and tuple(r.trajectory[K]) in watched):
            # Adapt only where Hold is not allowed: K_i <= T, or its cell is left unwatched
            v.append(
                Violation(
                    "adapt_timing",
                    a.robot,
                    f"Adapt needs K_i <= T, but K_i = {'inf' if K is None else K} and T = {T}",
                )
            )


def _close_rules(record: VInput, verifiers, v: list[Violation]) -> None:
    for q in record.clusters:
        if q.impact != 0:
            continue
        cells = {tuple(c) for c in q.unresolved}
        n = sum(1 for a in verifiers if cells & {tuple(c) for c in a.watch})
        if n > 1:
            v.append(
                Violation(
                    "close_overassigned",
                    None,
                    f"cluster {q.id} (I(q)=0) got {n} robots; at most one at close",
                )
            )
    blocked = any(r.blocked and not r.delivered for r in record.robots)
    if not blocked or verifiers:
        return
    upd = set(record.update)
    active = any(r.role == Role.VERIFY and r.id not in upd for r in record.robots)
    if not active and any(s.reach for s in record.standoffs):
        v.append(
            Violation(
                "close_no_verifier",
                None,
                "robots are blocked by unresolved claims and nobody is sent to look",
            )
        )
