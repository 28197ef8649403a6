"""vah-plus's verification module and its rules (docs/semantics.md, "vah-plus").

The paper's rules (Methodology / Verify-Adapt-Hold Assignment) pay for safety that
sensing already gives: with rho >= 1 a robot on its own trajectory always observes a
claimed cell one step before it could enter it (an adjacent cell is always in sight),
so holding its trusted plan never enters an unresolved cell. vah-plus keeps the
safety invariant and drops the redundant rules:

- **Hold by own sight.** A robot may Hold toward its first unresolved cell when its
  own trajectory observes that cell before reaching it (``sees_first`` in the record),
  or when a verifier watching that cell arrives before it would enter it: timing is
  per cluster (that verifier's travel time), not one global T.
- **Verifiers only where they pay.** An I(q) = 1 cluster needs a dedicated verifier
  only when some robot enters it without seeing it in time (the VAH rule, restricted
  to those clusters); any other verifier is optional, sent when its expected excess
  is below the expected cost it saves the robots heading for the cluster.
- **Adapt is always allowed** (a detour around unresolved cells is always safe).
- **Pricing** uses ``prior``, the method's estimate that a claimed cell is real. The
  claim is presumed false until one of its cells is observed real (prior 0: every
  robot Holds, nobody is sent); from then on prior = (r + 1) / (s + 2) over the s
  observed claimed cells, r of them real. A robot that Holds toward cluster q pays,
  if q blocks it, ``late_cost`` (walk to where it sees the cell, detour from there,
  against detouring now); if it Adapts it pays ``adapt_cost`` when the claim on its
  way is false. It Holds when P(blocked) * late_cost <= (1 - P(blocked)) * adapt_cost.

The record is VAH's `VInput` (whose ``sees_first`` says when a robot's own scans first
see its first unresolved cell) with these additions (`PlusInput`): per robot
``late_cost``, ``cluster`` and ``crossing``, the fleet's ``prior`` and
``real_observed``, and the event ``real`` (a claimed cell was observed real: the robots
heading for unresolved cells are re-assigned). Every answer VAH's rules accept is
accepted here too (they are stricter), so VAH's modules can drive vah-plus;
`validate_plus` is the check of every answer before it is executed.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from vah.verification.deterministic import DeterministicVerifier
from vah.verification.record import Assignment, RobotInfo, StandoffInfo, VAnswer, VInput
from vah.verification.roles import ROLE, Role
from vah.verification.validate import Violation, validate

#: VAH's codes that vah-plus replaces by its own per-cluster rules
RELAXED = frozenset(
    {"missing_dedicated_verifier", "hold_timing", "hold_unwatched", "adapt_timing", "e1_not_adapt"}
)


class PlusRobotInfo(RobotInfo):
    late_cost: int | None = Field(
        default=None,
        description="Extra moves if it Holds and that cell's cluster turns out real: walk to "
        "trajectory[sees_first], detour from there, against detouring now (None: no such detour).",
    )
    cluster: int | None = Field(default=None, description="Id of the cluster of trajectory[K].")
    crossing: int = Field(
        default=0, description="Unresolved cells of that cluster on its trajectory."
    )


class PlusInput(VInput):
    # the two overrides widen VInput's fields (event "real"; robots with the extra fields)
    event: Literal["initial", "E1", "E3", "retry", "real"] = Field(  # type: ignore[assignment]
        description="initial (t_H), E1 (watch resolved), E3 (close), retry (planning failed), "
        "real (a claimed cell was observed real: robots heading for unresolved cells "
        "are re-assigned)."
    )
    robots: list[PlusRobotInfo]  # type: ignore[assignment]
    prior: float = Field(
        0.0,
        description="The method's estimate that a claimed cell is real: 0 until one is "
        "observed real, then (r + 1) / (s + 2) over the s observed claimed cells, r real.",
    )
    real_observed: list[tuple[int, int]] = Field(
        default_factory=list, description="Claimed cells observed real."
    )


def _c(cs) -> set[tuple]:
    return {tuple(c) for c in cs}


def hold_ok(r: RobotInfo, watch_time: dict[tuple, int]) -> bool:
    """May robot r Hold? Its job is done, it never reaches an unresolved cell, its own
    trajectory sees the first one in time, or a verifier watching that cell arrives
    before the robot would enter it (per-cluster timing)."""
    if r.delivered or r.K is None:
        return True
    if r.sees_first is not None:
        return True
    t = watch_time.get(tuple(r.trajectory[r.K]))
    return t is not None and t < r.K


def watch_times(record: VInput, answer: VAnswer) -> dict[tuple, int]:
    """Cell -> earliest travel time of a verifier of this answer (or a busy one) that watches it."""
    so = {tuple(s.cell): s for s in record.standoffs}
    out: dict[tuple, int] = {}
    upd = set(record.update)
    for r in record.robots:  # verifiers already on their way keep their watch
        if r.role == Role.VERIFY and r.id not in upd and r.watch:
            for c in r.watch:
                out[tuple(c)] = min(out.get(tuple(c), 10**9), 0 if r.standoff is None else _eta(r))
    for a in answer.assignments:
        if ROLE[a.role] != Role.VERIFY or a.standoff is None:
            continue
        s = so.get(tuple(a.standoff))
        if s is None or a.robot not in s.reach:
            continue
        d = s.travel(a.robot)
        for c in a.watch:
            out[tuple(c)] = min(out.get(tuple(c), 10**9), d)
    return out


def _eta(r: RobotInfo) -> int:
    """Steps until an active verifier reaches its stand-off along its trajectory."""
    u = list(r.standoff or ())
    for k, c in enumerate(r.trajectory):
        if list(c) == u:
            return k
    return len(r.trajectory)


def validate_plus(record: VInput, answer: VAnswer) -> list[Violation]:
    """vah-plus's rules: VAH's structural rules (roles, stand-offs, watch sets, close),
    without the dedicated-verifier and global-T rules, plus

    - ``hold_unobserved``: a Hold whose first unresolved cell is neither seen in time by
      its own trajectory nor watched by a verifier arriving before it (``hold_ok``);
    - ``unobserved_cluster``: an I(q) = 1 cluster entered by a robot that does not see
      it in time, left without a dedicated verifier although a free robot could take an
      unused stand-off that sees it whole (VAH's maximality, for those clusters only);
    - ``deferred_cluster`` also on ``real`` events (I(q) = 0 clusters wait for the close);
    - a ``retry`` may give an idle robot that the close event sent another stand-off.
    """
    robots = {r.id: r for r in record.robots}
    v = [
        x
        for x in validate(record, answer)
        if x.code not in RELAXED and not _redirect(record, robots, x)
    ]
    upd = set(record.update)
    wt = watch_times(record, answer)
    for a in answer.assignments:
        r = robots.get(a.robot)
        if r is None or a.robot not in upd:
            continue
        if record.event == "E1" and a.role not in (Role.ADAPT, Role.HOLD):
            v.append(
                Violation(
                    "e1_not_adapt",
                    a.robot,
                    "a verifier whose watch resolved resumes as Adapt or Hold",
                )
            )
        if ROLE[a.role] == Role.HOLD and not hold_ok(r, wt):
            assert r.K is not None  # hold_ok is true without a K
            v.append(
                Violation(
                    "hold_unobserved",
                    a.robot,
                    f"Hold toward {list(r.trajectory[r.K])} (K_i = {r.K}), "
                    "which its trajectory does not observe in time and no verifier watches before",
                )
            )
    if record.event in ("initial", "real"):
        verifiers = [
            a for a in answer.assignments if ROLE[a.role] == Role.VERIFY and a.robot in upd
        ]
        # a PlusInput's event may be "real" too (record types VInput's narrower events)
        if str(record.event) == "real":
            for q in record.clusters:
                if q.impact == 0:
                    cells = _c(q.unresolved)
                    for a in verifiers:
                        if cells & _c(a.watch):
                            v.append(
                                Violation(
                                    "deferred_cluster",
                                    a.robot,
                                    f"cluster {q.id} has I(q)=0: deferred to the close event",
                                )
                            )
        _unobserved(record, verifiers, v)
    return v


def _redirect(record: VInput, robots: dict, x: Violation) -> bool:
    """A retry that gives an idle close verifier another stand-off re-routes a dispatch of
    the close event; it does not dispatch an idle robot anew (VAH's rule flags it)."""
    return (
        x.code == "idle_dispatched"
        and record.event == "retry"
        and x.robot in robots
        and robots[x.robot].role == Role.VERIFY
    )


def _unobserved(record: VInput, verifiers, v: list[Violation]) -> None:
    upd = set(record.update)
    blind = set()  # first cells the robots being assigned would reach unseen
    for r in record.robots:
        if r.id in upd and not r.delivered and r.K is not None and r.sees_first is None:
            blind.add(tuple(r.trajectory[r.K]))
    if not blind:
        return
    free = {r.id for r in record.robots if r.id in upd and not r.delivered} - {
        a.robot for a in verifiers
    }
    used = (
        {tuple(a.standoff) for a in verifiers if a.standoff is not None}
        | _c(record.busy_standoffs)
        | _c(record.exclude)
    )
    watched = set().union(*(_c(a.watch) for a in verifiers)) if verifiers else set()
    watched |= {
        tuple(c)
        for r in record.robots
        if r.role == Role.VERIFY and r.id not in upd
        for c in r.watch
    }
    for q in record.clusters:
        cells = _c(q.unresolved)
        if q.impact != 1 or not (cells & blind) or cells <= watched:
            continue
        whole = [
            s for s in record.standoffs if cells <= _c(s.visible) and tuple(s.cell) not in used
        ]
        if any(r in free for s in whole for r in s.reach):
            v.append(
                Violation(
                    "unobserved_cluster",
                    None,
                    f"cluster {q.id} (I(q)=1) is entered unseen and has no dedicated verifier",
                )
            )


class PlusVerifier:
    """The deterministic module of vah-plus (``deterministic-plus``): VAH's dedicated
    verifiers only for the clusters robots would enter unseen, optional verifiers where
    their expected excess is below what they save, Hold vs Adapt by expected cost
    (module docstring). E1: Hold when allowed and priced so, else Adapt. E3 and retry
    as VAH's deterministic module."""

    name = "deterministic-plus"

    def __init__(self) -> None:
        self.vah = DeterministicVerifier()

    def assign(self, record: VInput) -> VAnswer:
        if record.event in ("initial", "real"):
            return self._assign(record)
        # a verifier with no job left Adapts: it rests where it stands (as in VAH)
        if record.event == "E1":
            robots = {r.id: r for r in record.robots}
            return VAnswer(
                assignments=[
                    Assignment(
                        robot=r,
                        role=Role.ADAPT
                        if robots[r].delivered
                        else self._hold_or_adapt(record, r, {}),
                    )
                    for r in record.update
                ]
            )
        return self.vah.assign(record)

    # -- pricing ---------------------------------------------------------------------
    @staticmethod
    def _p_blocked(record: VInput, r: RobotInfo) -> float:
        p = float(getattr(record, "prior", 0.0))
        m = max(1, int(getattr(r, "crossing", 1)))
        return 1.0 - (1.0 - p) ** m

    def _expected(self, record: VInput, r: RobotInfo) -> tuple[float, float]:
        """(expected cost of Hold, expected cost of Adapt) for robot r."""
        pb = self._p_blocked(record, r)
        late = getattr(r, "late_cost", None) or 0
        adapt = r.adapt_cost if r.adapt_cost is not None else 10**6
        return pb * late, (1.0 - pb) * adapt

    def _hold_or_adapt(self, record: VInput, rid: int, wt: dict[tuple, int]) -> str:
        r = next(x for x in record.robots if x.id == rid)
        if r.delivered or r.K is None:
            return Role.HOLD
        if not hold_ok(r, wt):
            return Role.ADAPT
        t = wt.get(tuple(r.trajectory[r.K]))
        if t is not None and t < (r.sees_first if r.sees_first is not None else r.K):
            return Role.HOLD  # a verifier resolves it before the robot itself would see it
        hold, adapt = self._expected(record, r)
        return Role.HOLD if hold <= adapt else Role.ADAPT

    # -- initial and real events -------------------------------------------------------
    def _assign(self, record: VInput) -> VAnswer:
        robots = {r.id: r for r in record.robots}
        upd = list(record.update)
        job = [r for r in upd if not robots[r].delivered]
        notes: list[str] = []
        split: list[int] = []
        blind = {
            tuple(r.trajectory[r.K])
            for r in record.robots
            if r.id in set(upd) and not r.delivered and r.K is not None and r.sees_first is None
        }
        need = [
            q
            for q in record.clusters
            if q.impact == 1 and q.unresolved and _c(q.unresolved) & blind
        ]
        picks: list[tuple[int, tuple, frozenset]] = []
        if need:  # the VAH rule for the clusters entered unseen: a dedicated verifier each
            tasks = self.vah._tasks(record, need, job, notes, split)
            got = self.vah._match(record, tasks, job)
            picks = [(r, u, frozenset(tasks[a][2])) for a, (r, u) in sorted(got.items())]
            picks += self.vah._complete(record, need, picks, job, set(split))
        picks += self._optional(record, picks, job)
        out: dict[int, Assignment] = {}
        for r, u, w in picks:
            out[r] = Assignment(
                robot=r, role=Role.VERIFY, standoff=list(u), watch=[list(c) for c in sorted(w)]
            )
        wt = watch_times(record, VAnswer(assignments=list(out.values())))
        for r in upd:
            if r not in out:
                out[r] = Assignment(robot=r, role=self._hold_or_adapt(record, r, wt))
        return VAnswer(
            assignments=[out[r] for r in upd], notes=notes, split_clusters=sorted(set(split))
        )

    def _optional(
        self, record: VInput, picks, job: list[int]
    ) -> list[tuple[int, tuple, frozenset]]:
        """Verifiers that pay: for each unresolved I(q) = 1 cluster seen whole from some
        stand-off, the cheapest (robot, stand-off) by expected excess is sent when that
        excess is below the expected cost it saves the robots heading for q (each robot
        whose first unresolved cell is in q and who would see it only after the verifier
        arrives saves min(expected Hold cost, expected Adapt cost)). Greedy by net saving;
        distinct robots and stand-offs. Nothing is sent while the prior is 0."""
        if float(getattr(record, "prior", 0.0)) <= 0.0:
            return []
        robots = {r.id: r for r in record.robots}
        used = {u for _, u, _ in picks} | _c(record.busy_standoffs) | _c(record.exclude)
        busy_r = {r for r, _, _ in picks}
        watched = {c for _, _, w in picks for c in w}
        watched |= {
            tuple(c)
            for r in record.robots
            if r.role == Role.VERIFY and r.id not in set(record.update)
            for c in r.watch
        }
        heading: dict[int, list[RobotInfo]] = {}
        for r in record.robots:
            cid = getattr(r, "cluster", None)
            if not r.delivered and r.K is not None and cid is not None:
                heading.setdefault(cid, []).append(r)
        offers = []
        for q in record.clusters:
            cells = frozenset(_c(q.unresolved))
            if q.impact != 1 or not cells or cells <= watched or q.id not in heading:
                continue
            whole: list[StandoffInfo] = [s for s in record.standoffs if cells <= _c(s.visible)]
            for s in whole:
                u = tuple(s.cell)
                if u in used:
                    continue
                for v in job:
                    if v in busy_r or v not in s.reach:
                        continue
                    arrive = s.travel(v)
                    saved = 0.0
                    for h in heading[q.id]:
                        if h.id == v:
                            continue
                        seen = h.sees_first if h.sees_first is not None else h.K
                        assert seen is not None  # heading holds robots with a K only
                        if arrive < seen:
                            saved += min(self._expected(record, h))
                    own = robots[v]
                    if getattr(own, "cluster", None) == q.id:
                        saved += min(self._expected(record, own))  # it settles its own way too
                    gain = saved - s.cost(v)
                    if gain > 0:
                        offers.append((-gain, s.cost(v), v, u, q.id, cells))
        offers.sort()
        out = []
        done: set[int] = set()
        for _, _, v, u, qid, cells in offers:
            if v in busy_r or u in used or qid in done:
                continue
            out.append((v, u, cells))
            busy_r.add(v)
            used.add(u)
            done.add(qid)
        return out


# -- the LLM module under vah-plus's rules ---------------------------------------------------
PLUS_RULES = """\
4. Initial call and "real" event (a claimed cell was observed to be a real obstacle: the \
robots heading for unresolved cells are re-assigned). Verifiers are optional, with one \
exception: a cluster with impact 1 that some robot would enter without seeing it in time \
(its sees_first is null while its K is not) needs a dedicated verifier whose watch holds all \
its unresolved cells, when a free robot can reach an unused stand-off that sees it whole. \
Clusters with impact 0 are deferred to the close event. Idle (delivered) robots are not \
sent to verify before the close event; they Hold.
5. Timing is per cluster: a robot may Hold when K is null, or when sees_first is not null \
(its own trajectory observes trajectory[K] after sees_first steps, before it could enter it), \
or when a verifier watching trajectory[K] reaches its stand-off (travel time: on_path, \
else arrival, else reach) in fewer than K steps. Adapt is always allowed.
6. E1: every robot in "update" resumes its mission as Adapt, or as Hold where rule 5 allows.
"""

PLUS_OBJECTIVE = """\
Objective: within these rules, minimise the fleet's expected extra moves. "prior" is the \
estimated probability that a claimed cell is real (0 until one was observed real). A robot \
that Holds toward a cluster that turns out real pays late_cost (it walks to where it sees \
the cell, then detours); if it Adapts it pays adapt_cost when the claim on its way is \
false. With crossing unresolved cells of that cluster on its way, P(blocked) = 1 - (1 - \
prior)^crossing: Hold when P(blocked) * late_cost <= (1 - P(blocked)) * adapt_cost. Send a \
verifier only when its excess is below the expected cost it saves the robots heading for \
that cluster that would see it only after the verifier arrives. With prior 0 every robot \
Holds and nobody is sent.

"""

FIELDS = """\
- vah-plus adds per robot: late_cost, cluster (the id of the cluster of trajectory[K]) and \
crossing (unresolved cells of that cluster on its trajectory); and prior, real_observed \
(claimed cells observed to be real obstacles).
"""


def plus_prompt() -> str:
    """VAH's system prompt with rules 4-6 and the objective replaced by vah-plus's."""
    from vah.verification.llm import SYSTEM_PROMPT as P

    head, rest = P.split("4. Initial call", 1)
    _, tail = rest.split("7. E3", 1)
    mid, answer = tail.split("Objective:", 1)
    answer = answer.split("Answer with", 1)[1]
    head = head.replace("\nRoles:", FIELDS + "\nRoles:", 1)
    return head + PLUS_RULES + "7. E3" + mid + PLUS_OBJECTIVE + "Answer with" + answer


def make_plus_llm_verifier(cfg, backend=None):
    """The LLM module driving vah-plus: vah-plus's prompt and rules, fallback deterministic-plus."""
    from vah.verification.llm import make_llm_verifier

    return make_llm_verifier(cfg, backend, PlusVerifier(), plus_prompt(), validate_plus)
