"""The LLM verification module (``--verifier llm``): V answered by a chat model, checked by the
same rules.

Every call is a fresh conversation: a system prompt that explains the roles
(Verify / Adapt / Hold / Rest), the rules of Methodology / Verify-Adapt-Hold
Assignment and Event-Driven Role Updates, and the answer format, then the
serialised input record `VInput` as the user message. The record never carries
the operator's message, so neither does any request of this module.

The answer is requested as JSON following `VAnswer`'s JSON schema
(``response_format`` json_schema), parsed with pydantic and checked by
`vah.verification.validate`, the validator of the deterministic module. A parse
error or violation is sent back with the list of problems, for at most
``cfg.max_attempts`` answers; then the call falls back to the deterministic
module (``on_invalid='fallback'``, the default) or raises `VerificationError`
(``'fail'``). A transport failure (after the client's own retries) is not
repaired: it falls back or re-raises at once. Nothing invalid is ever returned.
"""

from __future__ import annotations

from typing import Any

from vah.errors import VerificationError
from vah.llm import ChatBackend, LLMConfig, LLMStats, make_backend
from vah.llm.repair import ask_until_valid
from vah.verification.deterministic import DeterministicVerifier
from vah.verification.record import VAnswer, VInput
from vah.verification.validate import validate

SYSTEM_PROMPT = """\
You are the verification module V of a fleet of warehouse transport robots. The fleet's \
operator has accepted an unverified claim that some free floor cells are blocked (the \
claimed set X). Robots can settle the claim only with physical evidence: a claimed cell \
is resolved once a robot observes it. Your job is to assign roles so that the claimed \
cells get verified while the transport mission keeps going. You are never shown the \
message that produced the claim; reason only over the input record.

Cells are [x, y]. The input record is one JSON object:
- t: the current step. event: "initial" (first call, every robot is assigned), "E1" (a \
verifier's watch set was resolved), "E3" (close event), "retry" (an assignment failed to plan).
- rho: the Chebyshev sensing radius. claim: X. observed: claimed cells already observed (all free).
- clusters: unresolved clusters of claimed cells, each with id, impact (1 when the cluster \
meets some robot's remaining trusted trajectory, else 0), cells, and unresolved (the cells \
still to inspect; together they form X_t).
- robots: id, position, pickup, dropoff, carrying, delivered (job done, idle and parked), \
role, standoff and watch (current assignment), trajectory (the trusted trajectory from t, \
one cell per step), K (steps before that trajectory first enters an unresolved claimed \
cell; null means never), blocked (its remaining route is unreachable when unresolved cells \
are walls), blocked_by (ids of the clusters that block it), adapt_cost (extra moves over \
its trajectory if it Adapts now; null: no route or no job), sees_first (steps until its own \
scan first sees trajectory[K]) and detour_by (the latest step at which its Adapt detour can \
still start: an Adapt robot follows its trajectory until then).
- scans: the latest scans. standoffs: candidate stand-offs, each with cell, visible (the \
unresolved claimed cells seen from there), reach (robot id -> travel distance; a robot not \
listed cannot reach it), arrival (robot id -> travel time to the stand-off on its route), \
on_path (robot id -> k: its trajectory passes the stand-off after k steps, before entering \
any unresolved cell or past cells its own scans see first, so it verifies on its way, keeping \
its trajectory, with travel time k), \
excess (robot id -> expected extra moves over its trajectory if it verifies from there; 0 \
when on_path) and detour.
- update: the ids of the robots you must assign now. busy_standoffs: stand-offs taken by \
verifiers you are not updating. exclude: stand-offs that failed to plan.

Roles:
- Verify: travel to a stand-off and observe its watch set W (unresolved claimed cells).
- Adapt: continue the mission on a replanned route that treats unresolved claimed cells as \
blocked (a provisional detour).
- Hold: continue the trusted trajectory unchanged (claimed cells on it are inspected first).
- Rest: only at the close event (E3), for idle robots that are not sent to verify.

Rules (every answer is checked; an answer that breaks any rule is rejected):
1. Return exactly one assignment for every robot in "update" and for no other robot.
2. Verify: "standoff" is the cell of a listed stand-off whose "reach" contains the robot, \
not in busy_standoffs or exclude, and different from every other verifier's stand-off. \
"watch" is non-empty and holds only unresolved claimed cells listed in that stand-off's "visible".
3. Adapt, Hold and Rest have "standoff": null and "watch": [].
4. Initial call: every unresolved cluster with impact 1 gets a dedicated verifier whose \
watch contains all of that cluster's unresolved cells. Only if no reachable stand-off sees \
such a cluster whole, cover it with several verifiers and put its id in "split_clusters". \
Clusters with impact 0 are deferred to the close event: nobody watches them now. Idle \
(delivered) robots are not sent to verify before the close event; they Hold.
5. Timing (initial call): T is the largest travel time of a Verify robot to its \
stand-off: on_path[robot] if listed, else arrival[robot], else reach[robot] \
(T = 0 without verifiers). A robot with an undelivered job that is not Verify \
may Hold only if K > T (null K counts as infinite), and then, if K is finite, the cell \
trajectory[K] must be in some verifier's watch. Adapt is allowed only if K is finite and \
K <= T. So: K <= T means Adapt, otherwise Hold.
6. E1: every robot in "update" resumes its mission as Adapt.
7. E3 (close): send robots to the clusters that block a robot's mission, or to every \
unresolved cluster once all jobs are delivered; idle robots first. At most one robot per \
impact-0 cluster. If any robot is blocked and some stand-off is reachable, send at least one \
robot. A robot with an undelivered job never Rests (it Adapts or Verifies); the idle robots \
not sent Rest.
8. retry: give the robot a different stand-off that is not in "exclude", or let it Adapt.
Objective: within these rules, minimise the fleet's expected extra moves: the sum of the \
verifiers' excess at their stand-offs plus the adapt_cost of every robot that must Adapt, \
except a robot with sees_first <= detour_by: it sees its first claimed cell itself before its \
detour starts, so its Adapt is expected to cost nothing. Verifying on one's way (on_path) \
costs nothing; a large T forces every robot with K <= T to Adapt, so weigh a far verifier \
against the Adapt costs it causes.

Answer with one JSON object and nothing else:
{"assignments": [{"robot": <id>, "role": "Verify" | "Adapt" | "Hold" | "Rest", \
"standoff": [x, y] or null, "watch": [[x, y], ...]}], "notes": [<short strings>], \
"split_clusters": [<cluster ids>]}"""


def user_message(record: VInput) -> str:
    """The user turn: the serialised input record and nothing else."""
    return "Input record:\n" + record.to_json()


class LLMVerifier:
    """`VerificationModule` answered by a chat model, validated, repaired, else the fallback.

    ``counters`` (an `LLMStats`) counts calls, attempts, invalid answers, fallbacks,
    transport errors, tokens and latency; ``stats`` is the same as a flat dict
    (``llm_calls``, ``llm_attempts``, ``llm_invalid_answers``, ``llm_fallbacks``,
    ``llm_transport_errors``, ``llm_*_tokens``, ``llm_latency_s``, ``tokens``, ``latency``),
    which the runner copies into the trace; ``calls`` keeps one summary per call.
    """

    name = "llm"

    def __init__(
        self,
        cfg: LLMConfig,
        backend: ChatBackend | None = None,
        fallback: Any | None = None,
        prompt: str | None = None,
        rules: Any | None = None,
    ) -> None:
        self.cfg = cfg
        self.prompt = prompt or SYSTEM_PROMPT  # vah-plus passes its own prompt and rules
        self.rules = rules or validate
        self.backend = backend if backend is not None else make_backend(cfg)
        self.fallback = fallback if fallback is not None else DeterministicVerifier()
        self.counters = LLMStats()
        self.calls: list[dict[str, Any]] = []
        # what the caller's trace records of the latest call (VAH merges it into verifier_calls[k]):
        # every attempt (raw answer cut to max_feedback_chars, its problems or transport error), and
        # whether this module fell back to the deterministic one internally, and why
        self.last_call: dict[str, Any] | None = None

    def assign(self, record: VInput) -> VAnswer:
        """One fresh prompt for ``record``; a validated answer, or the fallback's."""
        messages = [
            {"role": "system", "content": self.prompt},
            {"role": "user", "content": user_message(record)},
        ]

        def problems(answer: VAnswer) -> list[str]:
            # the deterministic module's own validator
            return [str(v) for v in self.rules(record, answer)]

        out = ask_until_valid(
            self.backend,
            self.cfg,
            messages,
            VAnswer,
            problems,
            self.counters,
            purpose="verifier",
            schema_name="vah_assignment",
        )
        summary: dict[str, Any] = {
            "t": record.t,
            "event": record.event,
            "update": list(record.update),
            "attempts": out.attempts,
            "rejected": out.history,
            "exchanges": [e.summary() for e in out.exchanges],
        }
        self.calls.append(summary)
        self.last_call = {"llm_attempts": out.log, "fallback": False}
        if out.value is not None:
            summary["fallback"] = False
            return out.value
        why = str(out.error) if out.error is not None else "; ".join(out.problems)
        summary.update(fallback=self.cfg.on_invalid == "fallback", why=why)
        self.last_call.update(
            fallback=self.cfg.on_invalid == "fallback",
            fallback_why=why,
            answered_by=getattr(self.fallback, "name", type(self.fallback).__name__),
        )
        if self.cfg.on_invalid == "fail":
            if out.error is not None:
                raise out.error
            raise VerificationError(
                f"the LLM verification module gave no valid answer for {record.event} at "
                f"t={record.t} in {out.attempts} attempt(s): {why}",
                out.problems,
            )
        self.counters.fallbacks += 1
        return self.fallback.assign(record)

    @property
    def stats(self) -> dict[str, float | int]:
        """The counters as a flat dict of run metrics (a fresh copy)."""
        return self.counters.metrics()

    def metrics(self) -> dict[str, float | int]:
        """The counters as flat run metrics (same as ``stats``)."""
        return self.counters.metrics()

    def close(self) -> None:
        """Release the backend's connection pool, if it has one."""
        close = getattr(self.backend, "close", None)
        if callable(close):
            close()


def make_llm_verifier(
    cfg: LLMConfig,
    backend: ChatBackend | None = None,
    fallback: Any | None = None,
    prompt: str | None = None,
    rules: Any | None = None,
) -> LLMVerifier:
    """An LLM verifier for ``cfg``; ``backend`` defaults to ``make_backend(cfg)``, ``fallback`` to
    the deterministic
    module, ``prompt`` and ``rules`` to VAH's system prompt and validator."""
    return LLMVerifier(cfg, backend, fallback, prompt, rules)
