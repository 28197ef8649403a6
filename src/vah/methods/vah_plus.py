"""vah-plus: Verify-Adapt-Hold without the rules that sensing makes redundant.

With rho >= 1 a robot on its own trajectory always observes a claimed cell one step
before it could enter it, so the paper's dedicated verifier for every I(q) = 1 cluster
and its one global T pay for safety the guard and sensing already give when every
claim is false. vah-plus is VAH (events E0-E3, the same V interface, the same
execution) with these changes, its rules in `vah.verification.plus` and
docs/semantics.md, "vah-plus":

- V's record (`PlusInput`) adds per robot ``late_cost`` (the price of learning late,
  at VAH's ``sees_first``, that its first cluster is real), ``cluster`` and
  ``crossing``, and the fleet's ``prior`` (0 until a claimed cell is observed real,
  then (r + 1) / (s + 2)).
- Its default module is ``deterministic-plus`` (`PlusVerifier`; ``--verifier
  deterministic``, the default, selects it); ``--verifier llm`` runs the LLM module
  under vah-plus's prompt and rules, falling back to ``deterministic-plus``. Every answer is checked
  by
  `validate_plus`; an invalid one is replaced by ``deterministic-plus``'s.
- Event ``real``: when a scan shows a claimed cell is real, the robots whose
  trajectories enter it are replanned at once and every robot still heading for an
  unresolved cell (verifiers excepted) is re-assigned by V with the new prior.
- A Hold after Verify or Adapt goes back to its job on its own belief (the true map
  and the observed real cells).
- Close: while jobs remain, a robot whose route is cut by unresolved cells in its own
  belief (an Adapt robot) Holds and goes to look itself (rho >= 1); the close call
  to V happens once every job is delivered, as in VAH.

With p = 0 (every claim false) no real cell is ever observed, the prior stays 0 and
every robot Holds on its trusted trajectory: the moves until T_M are Nominal's.
"""

from __future__ import annotations

from vah.methods.base import IDLE, JOB, STANDOFF, TRUTH, UNRESOLVED, Fleet
from vah.methods.registry import METHODS
from vah.methods.vah import VAH, build_record
from vah.verification import (
    PlusInput,
    PlusRobotInfo,
    PlusVerifier,
    VerificationModule,
    VInput,
    validate_plus,
)
from vah.verification.roles import Role
from vah.world import INF


def _route(fleet: Fleet, at: int, wps: tuple[int, ...], walls: frozenset[int]) -> int:
    total = 0
    for g in wps:
        d = fleet.grid.distances(g, walls)[at]
        if d >= INF:
            return INF
        total, at = total + d, g
    return total


def plus_record(fleet: Fleet, rec: VInput, event: str) -> PlusInput:
    """VAH's record with vah-plus's additions (module docstring)."""
    xt = fleet.unresolved()
    of = {c: q for q in fleet.extra["clusters"] for c in q.cells}
    parked = fleet.parked_cells()
    robots = []
    for r in rec.robots:
        i = r.id
        extra: dict = {}
        if r.K is not None and not fleet.robots[i].delivered:
            cells = fleet.robots[i].plan.suffix(fleet.t).cells
            x = cells[r.K]
            sees = r.sees_first  # VAH's: when its own scans first see x
            q = of.get(x)
            qc = (q.cells & xt) if q is not None else frozenset({x})
            extra["cluster"] = q.id if q is not None else None
            extra["crossing"] = len(qc & set(cells[r.K :]))
            if sees is not None:
                p = fleet.robots[i].pos
                walls = (qc | fleet.known_real | parked) - {p}
                job = fleet.job_waypoints(i)
                now = _route(fleet, p, job, walls)
                j = fleet.jobs[i]
                rest = job[1:] if len(job) == 2 and j.pickup in cells[: sees + 1] else job
                walked = sum(
                    1 for a, b in zip(cells[:sees], cells[1 : sees + 1], strict=True) if a != b
                )
                late = _route(fleet, cells[sees], rest, walls)
                if now < INF and late < INF:
                    extra["late_cost"] = max(0, walked + late - now)
        robots.append(PlusRobotInfo(**r.model_dump(), **extra))
    s = len(fleet.X) - len(xt)
    r_ = len(fleet.known_real)
    prior = 0.0 if r_ == 0 else (r_ + 1) / (s + 2)
    g = fleet.grid
    data = rec.model_dump()
    data.update(
        event=event,
        robots=robots,
        prior=prior,
        real_observed=[g.cell(c) for c in sorted(fleet.known_real)],
    )
    return PlusInput(**data)


class VAHPlus(VAH):
    """VAH with vah-plus's record, rules, default module and events (module docstring)."""

    rules = staticmethod(validate_plus)

    def __init__(
        self,
        verifier: VerificationModule | None = None,
        verifier_name: str = "deterministic",
        reassign: bool = True,
        **kw,
    ) -> None:
        """``reassign``: call V (event ``real``) when a claimed cell is observed real (False
        for the ablation: every robot keeps its role; the real cell is only avoided)."""
        if verifier is None and verifier_name in ("deterministic", "deterministic-plus"):
            verifier = PlusVerifier()
        elif (
            verifier is not None
            and getattr(verifier, "name", None) == "llm"
            and getattr(verifier, "prompt", None) is not None
        ):
            from vah.verification.plus import make_plus_llm_verifier

            # an LLM module (name "llm", with a prompt) carries its endpoint and backend
            verifier = make_plus_llm_verifier(verifier.cfg, verifier.backend)  # type: ignore[attr-defined]
        super().__init__(verifier, verifier_name, **kw)
        # VAH types its fallback as VAH's deterministic module; vah-plus falls back to its own
        self.fallback = PlusVerifier()  # type: ignore[assignment]
        self.n_real = 0
        self.reassign = reassign

    def build(
        self, fleet: Fleet, event: str, update: list[int], exclude: tuple[int, ...] = ()
    ) -> VInput:
        # a real event is priced like the initial call (stand-offs of I(q) = 1 clusters)
        rec = build_record(
            fleet,
            "initial" if event == "real" else event,
            update,
            exclude,
            self.on_path,
            self.pricing,
            self.adapt_slack,
            self.lazy_on_path,
        )
        return plus_record(fleet, rec, event)

    def apply(self, fleet: Fleet, answer) -> list[int]:
        rs = fleet.robots
        prev = {a.robot: (rs[a.robot].role, rs[a.robot].purpose) for a in answer.assignments}
        todo = super().apply(fleet, answer)
        for a in answer.assignments:
            i = a.robot
            role, purpose = prev[i]
            if a.role != Role.HOLD:
                continue
            if rs[i].delivered:
                # a verifier with no job left rests where it stands, as after Adapt
                if rs[i].purpose != IDLE:
                    rs[i].belief = UNRESOLVED
                    if self.rest(fleet, i):  # off a station a job still needs
                        todo.append(i)
            elif role in (Role.ADAPT, Role.VERIFY) or purpose == STANDOFF:
                fleet.set_target(i, JOB)  # back to its job on its own belief
                todo.append(i)
        return todo

    def _avoid_known(self, fleet: Fleet) -> None:
        kr = fleet.known_real
        if kr:
            hit = [
                i
                for i in range(fleet.n)
                if not kr.isdisjoint(fleet.robots[i].plan.suffix(fleet.t).cells[1:])
            ]
            if hit:
                fleet.plan(hit, fresh=hit)

    def begin(self, fleet: Fleet) -> None:
        self._avoid_known(fleet)  # real cells seen at t_H: nothing at p = 0
        self.n_real = len(fleet.known_real)
        super().begin(fleet)

    def update(self, fleet: Fleet, seen: frozenset[int]) -> None:
        super().update(fleet, seen)
        if len(fleet.known_real) > self.n_real:
            self.n_real = len(fleet.known_real)
            self._avoid_known(fleet)
            upd = (
                [i for i in fleet.active() if i not in self.active and self._heading(fleet, i)]
                if self.reassign
                else []
            )
            if upd:
                fleet.log("real", robots=upd)
                todo = self.apply(fleet, self.call(fleet, "real", upd))
                if todo:
                    fleet.plan(self._order(fleet, todo))

    @staticmethod
    def _heading(fleet: Fleet, i: int) -> bool:
        xt = fleet.Xt
        return any(c in xt for c in fleet.robots[i].plan.suffix(fleet.t).cells)

    def _close(self, fleet: Fleet) -> list[int]:
        if fleet.vis.rho < 1 or not fleet.Xt:
            return super()._close(fleet)
        jobs = fleet.active()
        if not jobs:
            return super()._close(fleet)
        # a robot cut off in its own belief goes to look itself: it sees every cell before entering
        # it
        out = []
        for i in jobs:
            r = fleet.robots[i]
            if (
                r.belief == UNRESOLVED
                and i not in self.active
                and not fleet.reachable(i, fleet.job_waypoints(i))
            ):
                r.belief, r.role = TRUTH, Role.HOLD
                fleet.set_target(i, JOB)
                out.append(i)
        if out:
            fleet.log("hold_blocked", robots=out)
        return out


METHODS.register(
    "vah-plus",
    "VAH without what sensing makes redundant: Hold by own sight, per-cluster timing, "
    "verifiers only where they pay, re-assignment when a claimed cell proves real",
    VAHPlus,
    verifies=True,
)
