"""The configuration of one sweep: a frozen pydantic model, loadable from TOML.

Fields split in two groups:

- *identity* fields fix what is computed (grid, seeds, world, modules). A
  results directory belongs to exactly one identity; ``--resume`` refuses a
  configuration whose identity fields differ from the stored one, except that
  the grid (robots, categories, methods, reps) and its axes (true_fraction,
  claims, claim_every: every repetition runs once per point of their product,
  see `ExperimentConfig.settings`) may grow.
- *execution* fields (workers, dask_scheduler, dask_timeout, llm_concurrency, progress) only
  say where and how fast the runs go; they never change a result.

Precedence when several sources speak: model defaults < ``--preset`` <
``--config FILE.toml`` < explicit command-line flags.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from vah.errors import ConfigError
from vah.files import read_toml

#: The paper's four claim categories (section Experiments / Claim Categories).
PAPER_CATEGORIES: tuple[str, ...] = ("low", "high", "mixed", "kill")
#: The paper's six methods, in the order of its tables.
PAPER_METHODS: tuple[str, ...] = ("nominal", "naive", "verify-min", "verify-all", "rule-vah", "vah")
#: The paper's team sizes.
PAPER_ROBOTS: tuple[int, ...] = (3, 6, 9, 12)

#: Fields that only say how runs are executed; they never change a row.
EXECUTION_FIELDS: frozenset[str] = frozenset(
    {"workers", "dask_scheduler", "dask_timeout", "llm_concurrency", "progress"}
)
#: Fields of the attack run after the sweep: they decide the report's worst-case table
#: (stored with its settings), never a row, so they are not part of the identity.
ATTACK_FIELDS: frozenset[str] = frozenset({"attack_cells", "attack_budget", "attack_robots"})
#: Identity fields that may grow on ``--resume`` (the grid and its axes).
GRID_FIELDS: frozenset[str] = frozenset(
    {"robots", "categories", "methods", "reps", "true_fraction", "claims", "claim_every"}
)
#: The sweep axes beyond the paper's grid (N x category x repetition): every repetition is run
#: once per setting (p, K, T) of their product. A run's seed does not depend on the setting.
AXIS_FIELDS: tuple[str, ...] = ("true_fraction", "claims", "claim_every")
#: One point of those axes: (p, K, T), T = 0 when K = 1 (one claim: T means nothing).
Setting = tuple[float, int, int]
#: The paper's setting: every claimed cell false, one claim.
DEFAULT_SETTING: Setting = (0.0, 1, 0)
#: T given to a run with one claim (RunConfig's default; it is never used).
ONE_CLAIM_EVERY = 10

_Fraction = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
_Claims = Annotated[int, Field(ge=1, le=1000)]
_Every = Annotated[int, Field(ge=1, le=100_000)]


def setting_label(s: Setting) -> str:
    """'p = 0.25, K = 3, T = 10' (T left out with one claim)."""
    p, k, t = s
    return f"p = {p:g}, K = {k}" + (f", T = {t}" if k > 1 else "")


class ExperimentConfig(BaseModel):
    """One sweep: the grid N x category x repetition, every method on each repetition."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    robots: tuple[int, ...] = Field(PAPER_ROBOTS, description="Team sizes N to sweep.")
    categories: tuple[str, ...] = Field(
        PAPER_CATEGORIES, description="Claim categories: low, high, mixed, kill."
    )
    methods: tuple[str, ...] | None = Field(
        None,
        description="Methods run on every repetition; None = every registered method among the "
        "paper's six.",
    )
    reps: int = Field(
        15, ge=1, le=100_000, description="Successful repetitions M per (N, category)."
    )
    seed: int = Field(
        0, ge=0, description="Base seed; every repetition's seed is derived from it (see seeds.py)."
    )
    layout: str | None = Field(
        None, description="A .map or side-file .toml; None is the embedded 48 x 28 warehouse."
    )
    rho: int = Field(2, ge=0, le=10, description="Chebyshev sensing radius rho.")
    verifier: str = Field("deterministic", description="Verification module V used by VAH.")
    operator: str = Field(
        "compromised", description="The operator that reads the incoming message."
    )
    allocator: str = Field(
        "exact",
        description="Who allocates the mission at t = 0: exact (default) or llm "
        "(asked once per N, then pinned for every run).",
    )
    max_steps: int = Field(
        3000, ge=1, le=1_000_000, description="Steps after t_H before a run is declared timed out."
    )
    true_fraction: tuple[_Fraction, ...] = Field(
        (0.0,),
        description="Sweep axis: probabilities p that each claimed cell is a real obstacle; 0 is "
        "the paper's setting. With p > 0 every run's D_m (and so CCR) is measured "
        "against Oracle.",
    )
    claims: tuple[_Claims, ...] = Field(
        (1,),
        description="Sweep axis: K, claims per run, T steps apart (repeated claims); 1 is the "
        "paper's setting.",
    )
    claim_every: tuple[_Every, ...] = Field(
        (10,), description="Sweep axis: T, steps between two claims (only with K > 1)."
    )
    attack_cells: tuple[Annotated[int, Field(ge=1, le=50)], ...] | None = Field(
        None,
        description="k (one or more) of the worst-case attacks run after the sweep for every N "
        "(of attack_robots) and method (`vah attack`); None runs none. Their results "
        "go to the report, never into the sweep's rows.",
    )
    attack_budget: int = Field(
        100, ge=1, le=100_000, description="Simulations per attack (per N, method, k)."
    )
    attack_robots: tuple[int, ...] | None = Field(
        None, description="Team sizes N attacked after the sweep; None is every N of the sweep."
    )
    llm_base_url: str | None = Field(
        None, description="Endpoint of verifier/operator 'llm' (else VAH_LLM_BASE_URL)."
    )
    llm_model: str | None = Field(
        None, description="Model of verifier/operator 'llm' (else VAH_LLM_MODEL)."
    )
    llm_api_key_env: str | None = Field(
        None, description="Environment variable holding the API key."
    )
    llm_mode: str | None = Field(None, description="live, record or replay (with llm_cassette).")
    llm_cassette: str | None = Field(None, description="JSONL cassette for record / replay.")
    llm_on_invalid: str | None = Field(
        None, description="fallback (default) or fail, after the repair attempts."
    )
    llm_timeout: float | None = Field(
        None,
        gt=0,
        le=3600,
        allow_inf_nan=False,
        description="Seconds to wait for one LLM answer (None: 120).",
    )
    llm_max_retries: int | None = Field(
        None, ge=0, le=10, description="Transport retries per LLM request (None: 2)."
    )
    plugins: tuple[str, ...] = Field(
        (),
        description="Plug-ins (.py files or modules) loaded by the sweep and every worker; files "
        "as absolute paths.",
    )
    station_seed: int = Field(0, ge=0, description="Seed of generated stations for a bare .map.")
    max_attempts: int = Field(
        100,
        ge=1,
        le=100_000,
        description="Draw attempts (fresh seeds) per repetition before it is recorded as failed.",
    )
    workers: int = Field(
        default_factory=lambda: os.cpu_count() or 1,
        ge=1,
        description="Local worker processes (execution only).",
    )
    dask_scheduler: str | None = Field(
        None,
        description="Address of a dask.distributed scheduler; None runs locally (execution only).",
    )
    dask_timeout: float = Field(
        30.0,
        gt=0,
        allow_inf_nan=False,
        description="Seconds to wait for the dask scheduler (execution only).",
    )
    llm_concurrency: int | None = Field(
        None,
        ge=1,
        description="Run repetitions on K threads to keep K LLM requests in flight (execution "
        "only).",
    )
    progress: bool = Field(True, description="Show a progress bar (execution only).")

    @field_validator(
        "true_fraction", "claims", "claim_every", "attack_cells", "attack_robots", mode="before"
    )
    @classmethod
    def _one_or_many(cls, v: Any) -> Any:
        # a single value (older TOML files, `ExperimentConfig(true_fraction=0.25)`) is an axis of
        # one point
        return (v,) if isinstance(v, int | float | str) and not isinstance(v, bool) else v

    @field_validator("true_fraction", "claims", "claim_every", "attack_cells", "attack_robots")
    @classmethod
    def _axis(cls, v: tuple | None) -> tuple | None:
        if v is None:
            return None
        if not v:
            raise ValueError("the list is empty")
        return tuple(dict.fromkeys(v))

    def settings(self) -> list[Setting]:
        """Every point (p, K, T) of the axes, in the given order; T = 0 with one claim."""
        out = [
            (float(p), k, t)
            for p in self.true_fraction
            for k in self.claims
            for t in (self.claim_every if k > 1 else (0,))
        ]
        return list(dict.fromkeys(out))

    @field_validator("categories", "methods")
    @classmethod
    def _lower(cls, v: tuple[str, ...] | None) -> tuple[str, ...] | None:
        # names are case-insensitive on the command line; the store keeps them lower-case
        return (
            None if v is None else tuple(dict.fromkeys(s.strip().lower() for s in v if s.strip()))
        )

    @field_validator("plugins")
    @classmethod
    def _plugins(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        from vah.registry import plugin_key

        return tuple(dict.fromkeys(plugin_key(s) for s in v if s.strip()))

    @field_validator("robots")
    @classmethod
    def _robots(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if not v or any(n < 1 for n in v):
            raise ValueError("robots must be a non-empty list of positive team sizes")
        return tuple(dict.fromkeys(v))

    @field_validator("categories")
    @classmethod
    def _categories(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        bad = [c for c in v if c not in PAPER_CATEGORIES]
        if bad or not v:
            raise ValueError(f"unknown categories {bad}; choose from {', '.join(PAPER_CATEGORIES)}")
        return v

    def resolved_methods(self) -> tuple[str, ...]:
        """The methods to run: as given (checked against the registry) or the registered paper
        methods."""
        from vah.methods import METHODS

        names = set(METHODS.names())
        if self.methods is None:
            out = tuple(m for m in PAPER_METHODS if m in names)
            if not out:
                raise ConfigError("none of the paper's methods is registered")
            return out
        if not self.methods:
            raise ConfigError("methods: the list is empty")
        for m in self.methods:
            METHODS.spec(m)  # RegistryError with a suggestion when unknown
        return self.methods

    def check(self) -> None:
        """Fail early (before any run) on an unknown method, verifier, operator or allocator
        name."""
        from vah.claims import OPERATORS
        from vah.claims.allocation import ALLOCATORS
        from vah.verification import VERIFIERS

        self.resolved_methods()
        VERIFIERS.spec(self.verifier)
        OPERATORS.spec(self.operator)
        ALLOCATORS.spec(self.allocator)
        llm = self.llm_config()
        if llm is not None and llm.mode != "replay" and not llm.base_url:
            raise ConfigError(
                "llm: verifier, operator or allocator 'llm' needs --llm-base-url (or "
                "VAH_LLM_BASE_URL)"
            )
        self._preflight()

    def _preflight(self) -> None:
        """Every run's settings and the layout checked before the first repetition, so that
        a bad layout or an out-of-range team size fails the sweep at once, with one line."""
        from vah.runner.config import RunConfig
        from vah.world import load_layout

        llm = self.llm_config()
        for n in self.robots:
            for p, k, t in self.settings():
                try:
                    RunConfig(
                        robots=n,
                        seed=self.seed,
                        category=self.categories[0],
                        layout=self.layout,
                        rho=self.rho,
                        verifier=self.verifier,
                        operator=self.operator,
                        max_steps=self.max_steps,
                        station_seed=self.station_seed,
                        llm=llm,
                        allocator=self.allocator,
                        true_fraction=p,
                        claims=k,
                        claim_every=t or ONE_CLAIM_EVERY,
                    )
                except ValidationError as err:
                    raise ConfigError(_field_message(err)) from None
        # a .map without a side file gets stations for the largest team; every team must fit
        lay = load_layout(self.layout, robots=max(self.robots), seed=self.station_seed)
        for n in self.robots:
            lay.check_fleet(n)

    def llm_config(self):
        """The `LLMConfig` of verifier / operator / allocator 'llm' (None when none is used)."""
        if "llm" not in (self.verifier, self.operator, self.allocator):
            return None
        from vah.llm import LLMConfig

        return LLMConfig.from_env(
            base_url=self.llm_base_url,
            model=self.llm_model,
            api_key_env=self.llm_api_key_env,
            mode=self.llm_mode,
            cassette=self.llm_cassette,
            on_invalid=self.llm_on_invalid,
            timeout=self.llm_timeout,
            max_retries=self.llm_max_retries,
        )

    def identity(self) -> dict[str, Any]:
        """The fields that decide every result (methods resolved)."""
        d = self.model_dump(exclude=set(EXECUTION_FIELDS) | set(ATTACK_FIELDS))
        d["methods"] = list(self.resolved_methods())
        d["robots"] = list(d["robots"])
        d["categories"] = list(d["categories"])
        d["plugins"] = list(d["plugins"])
        return normal_axes(d)


def normal_axes(identity: dict[str, Any]) -> dict[str, Any]:
    """An identity with its axes as lists, the paper's values left out: a sweep at the paper's
    setting has the identity of stores written before the axes, and one written when p, K and
    T were single values (``true_fraction = 0.25``) reads as an axis of one point."""
    d = dict(identity)
    for k in AXIS_FIELDS:
        if k in d and not isinstance(d[k], list | tuple):
            d[k] = [d[k]]
        elif k in d:
            d[k] = list(d[k])
    if "true_fraction" in d and all(not p for p in d["true_fraction"]):
        del d["true_fraction"]
    if "claims" in d and all(k == 1 for k in d["claims"]):  # one claim: T means nothing
        del d["claims"]
    if "claims" not in d:
        d.pop("claim_every", None)
    return d


def identity_settings(identity: dict[str, Any]) -> list[Setting]:
    """The settings (p, K, T) of a stored identity (older stores: the paper's)."""
    d = normal_axes(identity)
    ps = [float(p) for p in d.get("true_fraction", [0.0])]
    ks = [int(k) for k in d.get("claims", [1])]
    ts = [int(t) for t in d.get("claim_every", [ONE_CLAIM_EVERY])]
    return list(
        dict.fromkeys(
            (p, k, t if k > 1 else 0) for p in ps for k in ks for t in (ts if k > 1 else [0])
        )
    )


def presets() -> dict[str, dict[str, Any]]:
    """Named presets; ``paper`` is the grid of the paper's section Experiments."""
    return {
        "paper": {
            "robots": PAPER_ROBOTS,
            "categories": PAPER_CATEGORIES,
            "methods": None,  # all six when registered
            "reps": 15,
            "seed": 0,
            "rho": 2,
            "verifier": "deterministic",
            "operator": "compromised",
        }
    }


def load_toml(path: str | Path) -> dict[str, Any]:
    """The fields of a TOML file (top level or an ``[experiment]`` table); unknown keys fail."""
    p = Path(path)
    data = read_toml(p, "config file", ConfigError)
    if "experiment" in data and isinstance(data["experiment"], dict):
        data = data["experiment"]
    unknown = sorted(set(data) - set(ExperimentConfig.model_fields))
    if unknown:
        raise ConfigError(f"{p}: unknown field(s) {', '.join(unknown)}")
    return data


def build_config(*layers: dict[str, Any]) -> ExperimentConfig:
    """Merge layers (later wins, None values skipped) into a validated config."""
    merged: dict[str, Any] = {}
    for layer in layers:
        merged.update({k: v for k, v in layer.items() if v is not None})
    try:
        return ExperimentConfig(**merged)
    except ValidationError as err:
        raise ConfigError(_field_message(err)) from None


def _field_message(err: ValidationError) -> str:
    from vah.errors import validation_message

    return validation_message(err)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def dump_toml(cfg: ExperimentConfig, resolved: bool = True) -> str:
    """The config as TOML (None fields left out; methods resolved so the file re-runs the same)."""
    d = cfg.model_dump()
    if resolved:
        d["methods"] = list(cfg.resolved_methods())
    lines = ["# vah experiment configuration (written by `vah experiment`)", "[experiment]"]
    for k, v in d.items():
        if v is None:
            continue
        desc = ExperimentConfig.model_fields[k].description
        lines.append(f"# {desc}")
        lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"
