"""The input record and the answer of the verification module V (paper, Eq. vah_assignment).

V(X, X_t^obs, {(q, I(q))}_{q in Q_t}, {(gamma_i, a_i)}, L_t, C_t, R_t^upd) = {a_i^new}.
The record is typed, immutable and serialises to compact JSON: it is the LLM
module's prompt. It never contains the operator's message. Cells are [x, y].
"""

from __future__ import annotations

import json
from typing import Any, Literal, Self

from pydantic import BaseModel, ConfigDict, Field

from vah import native

# compact JSON of the records' robots and stand-offs in C (`_dump.c`); None: pydantic
_native: Any = native.load("vah.verification._dump")

Cell = tuple[int, int]
AnswerRole = Literal["Verify", "Adapt", "Hold", "Rest"]  # what V may answer (a subset of Role)
Event = Literal["initial", "E1", "E3", "retry"]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    @classmethod
    def trusted(cls, **values: Any) -> Self:
        """An instance from values that already have their declared types (the fleet's
        own state: ints, (x, y) tuples, lists, dicts), without validation: what
        ``model_construct`` makes, minus its per-field alias and default handling, which
        a record of a thousand robots called once per robot and stand-off. Every field
        must be given (a programming error otherwise)."""
        return cls.of(values)

    @classmethod
    def of(cls, values: dict[str, Any]) -> Self:
        """``trusted`` from a dict of every field, which the instance keeps (the hot
        loops of a record build it once per robot: no keyword arguments in between)."""
        if len(values) != len(cls.__pydantic_fields__):
            missing = sorted(set(cls.__pydantic_fields__) - set(values))
            raise TypeError(f"{cls.__name__}.trusted needs every field; missing {missing}")
        m: Self = cls.__new__(cls)
        _set(m, "__dict__", values)
        _set(m, "__pydantic_fields_set__", set(values))
        _set(m, "__pydantic_extra__", None)
        _set(m, "__pydantic_private__", None)
        return m


_set = object.__setattr__


class ClusterInfo(_Frozen):
    id: int = Field(description="Cluster id q (stable for the whole run).")
    impact: int = Field(description="I(q): 1 when q meets a remaining trusted trajectory at t_H.")
    cells: list[Cell] = Field(description="All cells of q.")
    unresolved: list[Cell] = Field(
        description="q intersected with X_t: the cells still to inspect."
    )


class RobotInfo(_Frozen):
    id: int
    position: Cell = Field(description="p_i(t).")
    pickup: Cell = Field(description="s_i.")
    dropoff: Cell = Field(description="g_i.")
    carrying: bool = Field(description="Has collected its resource.")
    delivered: bool = Field(description="Job done: idle, parked on its drop-off.")
    role: str | None = Field(description="Current role of a_i (None before the initial call).")
    standoff: Cell | None = Field(default=None, description="Current stand-off u_i of a verifier.")
    watch: list[Cell] = Field(
        default_factory=list, description="Current watch set W_i of a verifier."
    )
    trajectory: list[Cell] = Field(description="gamma_i from t on (one cell per step).")
    K: int | None = Field(
        description="Steps before the trusted trajectory first reaches a cell of X_t (None = "
        "infinity)."
    )
    blocked: bool = Field(description="Its remaining route is unreachable with X_t as walls.")
    blocked_by: list[int] = Field(
        default_factory=list, description="Ids of unresolved clusters that block its route."
    )
    adapt_cost: int | None = Field(
        default=None,
        description="Extra moves over gamma_i if it Adapts now: its shortest route with X_t as "
        "walls minus the moves left on gamma_i (None: no such route, or no job left).",
    )
    sees_first: int | None = Field(
        default=None,
        description="Steps along gamma_i until the robot's own scan first sees its first "
        "unresolved cell (gamma_i at step K), None when it never does before step K.",
    )
    detour_by: int | None = Field(
        default=None,
        description="The latest step along gamma_i (before K) at which an Adapt detour can still "
        "start (within the executor's lazy-Adapt slack of the shortest detour); None "
        "without a detour.",
    )


class StandoffInfo(_Frozen):
    cell: Cell = Field(description="Candidate stand-off u.")
    visible: list[Cell] = Field(
        description="Unresolved claimed cells visible from u (Vis(u) with X_t)."
    )
    reach: dict[int, int] = Field(
        description="Robot id -> geometric A* distance d_i(u), feasible robots only."
    )
    arrival: dict[int, int] = Field(
        default_factory=dict,
        description="Robot id -> travel time to u along its mission (straight, or after its "
        "pickup when on the way); given on the initial call only, for stand-offs that "
        "see a cell of an I(q)=1 cluster (else d_i(u)).",
    )
    detour: dict[int, int] = Field(
        default_factory=dict, description="Robot id -> extra travel of its mission via u."
    )
    excess: dict[int, int] = Field(
        default_factory=dict,
        description="Robot id -> its expected extra moves over gamma_i when it verifies from u: "
        "to u, then on to its job with the cells u sees resolved (0 when on its way).",
    )
    on_path: dict[int, int] = Field(
        default_factory=dict,
        description="Robot id -> k when gamma_i reaches u after k steps: it verifies on its way, "
        "keeping gamma_i; its travel time to u is then k. Before any cell of X_t, or "
        "(lazy execution) past cells of X_t that its own scans see first: it then "
        "keeps gamma_i while a detour to u can still start, and detours only if they "
        "are real.",
    )

    def travel(self, robot: int) -> int:
        """Robot's travel time to u: along gamma_i when on its way, else its ``arrival``."""
        if robot in self.on_path:
            return self.on_path[robot]
        return self.arrival.get(robot, self.reach[robot])

    def cost(self, robot: int) -> int:
        """Robot's expected extra moves when it verifies from u (``excess``, else ``detour``)."""
        if robot in self.on_path:
            return 0
        return self.excess.get(robot, self.detour.get(robot, self.reach[robot]))


class ScanInfo(_Frozen):
    robot: int
    position: Cell
    claimed_seen: list[Cell] = Field(description="Claimed cells this robot observes now (L_t).")


class VInput(_Frozen):
    t: int
    event: Event = Field(
        description="initial (t_H), E1 (watch resolved), E3 (close), retry (planning failed)."
    )
    rho: int
    claim: list[Cell] = Field(description="X, the claimed cells.")
    observed: list[Cell] = Field(
        description="X_t^obs = X minus X_t, observed so far (all found free)."
    )
    clusters: list[ClusterInfo] = Field(description="Unresolved clusters Q_t with I(q).")
    robots: list[RobotInfo] = Field(description="Every robot's trajectory and assignment.")
    scans: list[ScanInfo] = Field(description="L_t, the latest scans.")
    standoffs: list[StandoffInfo] = Field(description="C_t, candidate stand-offs.")
    update: list[int] = Field(description="R_t^upd: the robots to assign now.")
    busy_standoffs: list[Cell] = Field(
        default_factory=list, description="Stand-offs of verifiers not being updated."
    )
    exclude: list[Cell] = Field(
        default_factory=list, description="Stand-offs that failed to plan (retry only)."
    )

    def to_json(self) -> str:
        return json.dumps(self.model_dump(mode="json"), separators=(",", ":"))


_K_KEY = b',"K":'  # RobotInfo's key after its trajectory; no other model has a key "K"
_NO_TRAJECTORY: dict[str, Any] = {"robots": {"__all__": {"trajectory"}}}
_UPDATE_KEY = b',"update":['  # VInput's field after standoffs
_SCANS_KEY = b',"scans":['  # VInput's field after robots


def _keys(names: tuple[str, ...]) -> tuple[bytes, ...]:
    """The JSON before each field's value in a model's object: '{"a":', ',"b":', ..."""
    return tuple(
        (b"{" if k == 0 else b",") + json.dumps(n).encode() + b":" for k, n in enumerate(names)
    )


# the models' fields in order and how the compiled encoder writes each value (b: a bool,
# s: a str or None, j: ints, cells, lists, int-keyed dicts, None)
_STANDOFF_NAMES = ("cell", "visible", "reach", "arrival", "detour", "excess", "on_path")
_STANDOFF_KEYS = _keys(_STANDOFF_NAMES)
_ROBOT_NAMES = (
    "id", "position", "pickup", "dropoff", "carrying", "delivered", "role", "standoff",
    "watch", "trajectory", "K", "blocked", "blocked_by", "adapt_cost", "sees_first", "detour_by",
)  # fmt: skip
_ROBOT_KINDS = bytes(
    b"b"[0] if n in ("carrying", "delivered", "blocked") else b"s"[0] if n == "role" else b"j"[0]
    for n in _ROBOT_NAMES
)
_ROBOT_KEYS = _keys(_ROBOT_NAMES)


def _rows_json(
    model: type[_Frozen],
    items: list[Any],
    names: tuple[str, ...],
    kinds: bytes,
    keys: tuple[bytes, ...],
    slot: int = -1,
    given: list[bytes] | None = None,
    memo: list | None = None,
) -> bytes | None:
    """A list of ``model`` instances as pydantic writes it, from the compiled encoder
    (one call for the list; the field at ``slot`` is ``given``'s JSON); None without
    the encoder, for another model or field order (an unvalidated model's JSON follows
    its dict: the encoder checks each), or a value it does not write as pydantic does.
    ``memo``: the rows of the last call with it, copied where the instance (frozen) and
    its given JSON are the same (a list the encoder keeps, one item per row)."""
    if _native is None or tuple(model.model_fields) != names:
        return None
    if memo is not None and len(memo) != len(items):
        memo[:] = [None] * len(items)
    # (None when an item is not exactly a ``model``: its JSON may have other fields)
    out: bytes | None = _native.rows(
        list(items), names, kinds, keys, slot, given or [], memo, model
    )
    return out


def _standoffs_json(standoffs: list[StandoffInfo]) -> bytes | None:
    """The stand-offs' JSON (`_rows_json`): their int dicts (a thousand robots' reach,
    arrival, detour, excess per stand-off) are most of a large record's bytes."""
    kinds = b"j" * len(_STANDOFF_NAMES)
    return _rows_json(StandoffInfo, standoffs, _STANDOFF_NAMES, kinds, _STANDOFF_KEYS)


_SCAN_NAMES = ("robot", "position", "claimed_seen")
_SCAN_KEYS = _keys(_SCAN_NAMES)
_STANDOFFS_KEY = b',"standoffs":['  # VInput's field after scans


_CLUSTER_NAMES = ("id", "impact", "cells", "unresolved")
_CLUSTER_KEYS = _keys(_CLUSTER_NAMES)


def _head_json(record: VInput) -> list[bytes] | None:
    """The JSON of the record's claim, observed and clusters fields (each key and value),
    from the compiled encoder, or None (V's records repeat X in all three)."""
    if _native is None:
        return None
    cj = _native.dumps(record.claim)
    oj = _native.dumps(record.observed)
    qj = _rows_json(ClusterInfo, record.clusters, _CLUSTER_NAMES, b"jjjj", _CLUSTER_KEYS)
    if cj is None or oj is None or qj is None:
        return None
    return [b',"claim":', cj, b',"observed":', oj, b',"clusters":', qj]


def _scans_json(scans: list[ScanInfo], memo: list | None = None) -> bytes | None:
    """The scans' JSON (`_rows_json`): one per robot, in every record."""
    return _rows_json(ScanInfo, scans, _SCAN_NAMES, b"jjj", _SCAN_KEYS, memo=memo)


def _robots_json(
    robots: list[RobotInfo], trajectories: list[bytes], memo: list | None = None
) -> bytes | None:
    """The robots' JSON (`_rows_json`), each ``trajectory`` given as JSON."""
    slot = _ROBOT_NAMES.index("trajectory")
    return _rows_json(
        RobotInfo, robots, _ROBOT_NAMES, _ROBOT_KINDS, _ROBOT_KEYS, slot, trajectories, memo
    )


def dump_json_spliced(record: VInput, trajectories: list[bytes]) -> bytes | None:
    """`json_parts_spliced` joined: ``record.model_dump_json().encode()``, or None."""
    parts = json_parts_spliced(record, trajectories)
    return None if parts is None else b"".join(parts)


def json_parts_spliced(
    record: VInput, trajectories: list[bytes], memo: dict[str, list] | None = None
) -> list[bytes] | None:
    """``record.model_dump_json().encode()`` in pieces (their join: the same bytes; a
    digest hashes them one by one, with no copy), from the record's JSON
    without its robots and stand-offs and theirs: a large fleet's trace keeps only the
    SHA-256 of these bytes. ``trajectories``: each robot's ``trajectory`` as JSON (robot
    order), most of them slices of JSON made once per plan (`build_record`). Where the
    compiled encoder is built, it writes the claim, observed and clusters fields
    (`_head_json`), the robots (`_robots_json`) and the scans (`_scans_json`), inserted
    in that order before the next key pydantic wrote (``standoffs`` or ``update``), and
    the stand-offs (`_standoffs_json`, before its last
    ``update`` key: only cells, without keys, follow it). Otherwise pydantic writes
    the robots without their trajectories, and each robot's JSON has its one ``"K"``
    key right after ``trajectory`` (field order), which no other part of the record
    has. None when a count disagrees (the caller then dumps the whole record).
    ``memo``: where the robots' and scans' rows are kept from call to call (`_rows_json`;
    a stream of records of one fleet, most of whose entries repeat)."""
    if type(record) is not VInput:  # an extended record has other fields
        return None
    if len(trajectories) != len(record.robots):
        return None
    so = _standoffs_json(record.standoffs)
    rm, sm = (
        (None, None)
        if memo is None
        else (memo.setdefault("robots", []), memo.setdefault("scans", []))
    )
    rj = _robots_json(record.robots, trajectories, rm)
    sj = _scans_json(record.scans, sm) if rj is not None else None
    exclude: dict[str, Any] = {"robots": True} if rj is not None else dict(_NO_TRAJECTORY)
    hj = _head_json(record) if sj is not None else None
    if sj is not None:
        exclude["scans"] = True
    if hj is not None:
        exclude.update(claim=True, observed=True, clusters=True)
    if so is not None:
        exclude["standoffs"] = True
    head = record.model_dump_json(exclude=exclude).encode()
    out: list[bytes]
    if sj is not None and rj is not None:  # robots, scans before the next field: standoffs, update
        key = _UPDATE_KEY if so is not None else _STANDOFFS_KEY
        at = head.find(key)
        if at < 0 or head.count(key) != 1:
            return None
        out = [head[:at], *(hj or ()), b',"robots":', rj, b',"scans":', sj, head[at:]]
    elif rj is not None:
        at = head.find(_SCANS_KEY)
        if at < 0 or head.count(_SCANS_KEY) != 1:
            return None
        out = [head[:at], b',"robots":', rj, head[at:]]
    else:
        parts = head.split(_K_KEY)
        if len(parts) != len(trajectories) + 1:
            return None
        out = [parts[0]]
        for tj, part in zip(trajectories, parts[1:], strict=True):
            out += (b',"trajectory":', tj, _K_KEY, part)
    if so is not None:  # into the last part
        last = out.pop()
        at = last.rfind(_UPDATE_KEY)
        if at < 0:
            return None
        out += (last[:at], b',"standoffs":', so, last[at:])
    return out


class Assignment(_Frozen):
    robot: int
    role: AnswerRole
    standoff: Cell | None = Field(default=None, description="u_i, for Verify only.")
    watch: list[Cell] = Field(default_factory=list, description="W_i, for Verify only.")


class VAnswer(_Frozen):
    assignments: list[Assignment]
    notes: list[str] = Field(
        default_factory=list, description="E.g. clusters that no single stand-off sees whole."
    )
    split_clusters: list[int] = Field(
        default_factory=list,
        description="Ids of I(q)=1 clusters no single stand-off sees whole (covered by several).",
    )
