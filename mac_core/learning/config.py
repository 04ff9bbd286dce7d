"""`LearnerConfig` and `TrainConfig`: one documented, validated description of an experiment (UI help and CLI --help come from here)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from functools import cache
from typing import ClassVar

from mac_core.field_help import field_docs
from mac_core.model.features import FEATURES
from mac_core.model.grid import PRESETS, GridError, GridSpec

from .estimators import default_vanilla_rollout

METHODS = ("mac", "vanilla")
METHOD_LABELS = {"mac": "MAC", "vanilla": "Vanilla AC"}
"""How figures, tables and the verdict name each method."""
"""The learners: MAC (MLMC rollouts of random length) and vanilla actor-critic (fixed-length rollouts)."""
TRAIN_METHODS = (*METHODS, "both")
"""What an experiment runs: one learner, or both side by side."""
VARIANTS = ("paper", "reference-code")
SCHEDULES = ("constant", "theory")
OPTIMIZERS = ("sgd", "adagrad", "adagrad-mac")
ROLLOUT_STARTS = ("continue", "restart")
MAX_EPISODE = 1_000_000
MAX_STEP = 1000.0
MAX_SEEDS = 10
MAX_BUDGET = 1_000_000_000
MAX_RECORD_POINTS = 5_000
FIELD_RANGES = {
    "t_max": (2, 1024),
    "vanilla_rollout": (0, 1024),
    "episode_length": (0, MAX_EPISODE),
    "seeds": (1, MAX_SEEDS),
    "budget": (1_000, MAX_BUDGET),
    "record_points": (20, MAX_RECORD_POINTS),
    "tau_points": (0, 5_000),
}
"""(smallest, largest) whole number of each numeric field ("seeds": how many); `validate` and the number
boxes of the Train page read these (a host may lower some: `mac_core.serving.limits.Limits.field_range`)."""


FIELD_LABELS = {
    "method": "Methods",
    "t_max": "T_max",
    "mlmc_variant": "MLMC variant",
    "vanilla_rollout": "Vanilla rollout N",
    "lr_actor": "Actor step size α",
    "lr_critic": "Critic step size β",
    "lr_reward": "Reward-tracker step size γ",
    "schedule": "Step-size schedule",
    "optimizer": "Optimiser",
    "features": "Features",
    "seeds": "Seeds",
    "budget": "Sample budget per run",
    "record_points": "Record points",
    "rollout_start": "Rollouts start",
    "episode_length": "Episode length",
    "lr_vanilla": "Vanilla's step size",
}
"""What the Train page's widgets call each field; messages about a field name it so."""


class ConfigError(ValueError):
    """A config field has an invalid value; the message starts with the field's name."""


@dataclass(frozen=True)
class LearnerConfig:
    """Settings of one learner (Algorithm 1, docs/design.md §4); `TrainConfig` adds the experiment around it.
    Defaults: the paper's 10×10 experiment (T_max 16, step size 0.005)."""

    method: str = "mac"
    """Gradient estimator: 'mac' (MLMC rollouts of random length) or 'vanilla' (fixed-length rollouts, plain mean)."""
    t_max: int = 16
    """MAC's maximum rollout length T_max: a power of two from 2 to 1024 (the paper: 8 on 6×6, 16 on 10×10)."""
    mlmc_variant: str = "paper"
    """MLMC level rule: 'paper' (a level j with 2^j > T_max drops the correction, unbiased) or 'reference-code' (j redrawn until 2^j ≤ T_max, as the authors' code)."""
    vanilla_rollout: int = 0
    """Vanilla AC's fixed rollout length N in samples per update; 0 = auto (the largest integer below MAC's mean rollout length: 3 for T_max 8, 4 for 16)."""
    lr_actor: float = 0.005
    """Actor step size α (the paper: 0.01 on 6×6, 0.005 on 10×10); in (0, 1000]."""
    lr_critic: float = 0.005
    """Critic step size β; in (0, 1000]."""
    lr_reward: float = 0.005
    """Average-reward tracker step size γ; in (0, 1000]."""
    lr_vanilla: float = 0.0
    """Vanilla AC's own step size for all three (α, β, γ), so each method can run at its own best; 0 = the same three as MAC; else in (0, 1000]."""
    schedule: str = "constant"
    """Step-size schedule: 'constant' (the paper's experiments) or 'theory': γ_t = γ(1+t)^-ν, β_t = β(1+t)^-ν, α_t = α(1+t)^-σ / sqrt(Σ_k≤t ‖h_k‖²)."""
    optimizer: str = "sgd"
    """'sgd' (the paper), 'adagrad' (per-coordinate AdaGrad on actor and critic, both methods; η stays plain) or 'adagrad-mac' (AdaGrad for MAC, SGD for vanilla: what the authors' code ran)."""
    rollout_start: str = "continue"
    """Where each rollout starts: 'continue' (where the last one ended: the paper's continuing chain) or 'restart' (every rollout from the start cell S, as a simulator that can only be reset). A fixed N never sees a reward more than N steps from S under 'restart'; MLMC's random length can."""
    episode_length: int = 0
    """Episodes: 0 = none (the paper); L > 0: an episode ends at the goal or after L samples, each rollout is cut where its episode ends, and a timed-out episode restarts at S (the authors' code: 200); 0 to 1,000,000."""
    features: str = "tabular"
    """What the learner sees of a state: 'tabular' (one-hot critic features, exact up to a constant; a softmax table for the actor), 'coords' (critic on the normalised row, column and bias: approximation error shows) or 'mlp' (actor and critic are the authors' two-layer ReLU networks, 64 and 64 units, on the cell's row, column and the goal's; needs a grid map)."""
    critic_radius: float = 100.0
    """Projection radius R_ω of the critic, ‖ω‖ ≤ R_ω, > 0. ‖ω*‖ is about 1.3 on paper-6x6 and 2.2 on paper-10x10, so 100 never binds there."""
    nu: float = 0.5
    """Exponent ν of the 'theory' schedule for γ_t and β_t, in (0, 1)."""
    sigma: float = 0.75
    """Exponent σ of the 'theory' schedule for α_t, in (0, 1) (σ > ν for two timescales)."""
    adagrad_eps: float = 1e-10
    """AdaGrad's ε in step/(sqrt(Σ grad²) + ε), > 0 (torch's default)."""

    _METHODS: ClassVar[tuple[str, ...]] = METHODS

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError naming the first invalid field."""
        _choice("method", self.method, self._METHODS)
        _choice("mlmc_variant", self.mlmc_variant, VARIANTS)
        _choice("schedule", self.schedule, SCHEDULES)
        _choice("optimizer", self.optimizer, OPTIMIZERS)
        _choice("features", self.features, FEATURES)
        _choice("rollout_start", self.rollout_start, ROLLOUT_STARTS)
        _integer("t_max", self.t_max, *FIELD_RANGES["t_max"])
        if self.t_max & (self.t_max - 1):
            raise ConfigError(f"t_max: must be a power of two (2, 4, 8, ..., 1024), got {self.t_max}")
        _integer("vanilla_rollout", self.vanilla_rollout, *FIELD_RANGES["vanilla_rollout"])
        _integer("episode_length", self.episode_length, *FIELD_RANGES["episode_length"])
        for name in ("lr_actor", "lr_critic", "lr_reward"):
            _step(name, getattr(self, name))
        if self.lr_vanilla is False or self.lr_vanilla != 0:  # 0: vanilla uses MAC's step sizes
            _step("lr_vanilla", self.lr_vanilla)
        _positive("critic_radius", self.critic_radius)
        _positive("adagrad_eps", self.adagrad_eps)
        for name in ("nu", "sigma"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (0 < x < 1):
                raise ConfigError(f"{name}: must be in (0, 1), got {x!r}")
        if self.optimizer != "sgd" and self.schedule == "theory":
            raise ConfigError(
                f"optimizer: {self.optimizer!r} with the 'theory' schedule would normalise the actor step twice; use one"
            )

    # -- what the learner reads (the options that depend on the method, resolved) ------------------------
    @property
    def rollout(self) -> int:
        """Vanilla AC's N: `vanilla_rollout`, or for 0 the largest integer below MAC's E[N]."""
        return self.vanilla_rollout or default_vanilla_rollout(self.t_max, self.mlmc_variant)

    @property
    def adagrad(self) -> bool:
        """Whether this learner steps with AdaGrad ('adagrad', or 'adagrad-mac' for MAC)."""
        return self.optimizer == "adagrad" or (self.optimizer == "adagrad-mac" and self.method == "mac")

    @property
    def step_sizes(self) -> tuple[float, float, float]:
        """This learner's base step sizes (α, β, γ) (`lr_vanilla` for vanilla AC when it is set)."""
        if self.method == "vanilla" and self.lr_vanilla:
            return (float(self.lr_vanilla),) * 3
        return float(self.lr_actor), float(self.lr_critic), float(self.lr_reward)

    @classmethod
    def paper(cls, grid: str = "paper-6x6", **kw) -> LearnerConfig:
        """The paper's settings for its two grids (T_max, learning rate)."""
        t_max, lr = {"paper-6x6": (8, 0.01), "paper-10x10": (16, 0.005)}[grid]
        return cls(**{**dict(t_max=t_max, lr_actor=lr, lr_critic=lr, lr_reward=lr), **kw})

    def learner(self, method: str | None = None) -> LearnerConfig:
        """The settings of one learner (this config's learner fields, with `method` if given)."""
        names = [f.name for f in fields(LearnerConfig)]
        kw = {name: getattr(self, name) for name in names}
        if method is not None:
            kw["method"] = method
        return LearnerConfig(**kw)

    @classmethod
    def help(cls, name: str) -> str:
        """The docstring line of a field (the UI's help text and the CLI's --help)."""
        return _help(cls).get(name, "")


@dataclass(frozen=True)
class TrainConfig(LearnerConfig):
    """An experiment: K seeds of MAC and/or vanilla actor-critic on one grid, compared on samples processed.
    The learner's settings are `LearnerConfig`'s fields (declared once, there)."""

    method: str = "both"
    """Which learners to run: 'mac', 'vanilla' or 'both' (side by side on the same sample budget)."""
    map: str | GridSpec = "paper-10x10"
    """The grid: a preset name (paper-6x6, paper-10x10, two-rooms, ...), a text map, or a GridSpec."""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """Random seeds, one run per seed and method (1 to 10 seeds); the charts show the mean and a 95% band."""
    budget: int = 10_000_000
    """Samples (environment steps) per run, the x axis of every chart; 1,000 to 1,000,000,000."""
    record_points: int = 500
    """How many times per run the exact metrics are recorded (20 to 5,000; fewer on grids over 900 states, where each record costs more)."""
    tau_points: int = 40
    """How many of those record points also compute the mixing time τ_mix(θ_t) (the costly one; 0 to 5,000, at most every record)."""

    _METHODS: ClassVar[tuple[str, ...]] = TRAIN_METHODS

    def __post_init__(self):
        object.__setattr__(self, "seeds", tuple(self.seeds) if not isinstance(self.seeds, int) else (self.seeds,))
        self.validate()

    # -- validation ----------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ConfigError naming the first invalid field."""
        try:
            self.grid_spec()
        except GridError as e:
            raise ConfigError(f"map: {e}") from None
        super().validate()
        lo, hi = FIELD_RANGES["seeds"]
        if not (lo <= len(self.seeds) <= hi):
            raise ConfigError(f"seeds: give {lo} to {hi} seeds, got {len(self.seeds)}")
        for s in self.seeds:
            _integer("seeds", s, 0, 2**32 - 1)
        if len(set(self.seeds)) != len(self.seeds):
            raise ConfigError("seeds: must be distinct")
        _integer("budget", self.budget, *FIELD_RANGES["budget"])
        _integer("record_points", self.record_points, *FIELD_RANGES["record_points"])
        _integer("tau_points", self.tau_points, *FIELD_RANGES["tau_points"])
        if self.features in ("coords", "mlp") and self.grid_spec() is None:
            raise ConfigError(f"features: {self.features!r} needs a grid map")

    def grid_spec(self) -> GridSpec:
        """The GridSpec this config's `map` names."""
        m = self.map
        if isinstance(m, GridSpec):
            return m
        if not isinstance(m, str):
            raise GridError(f"expected a preset name, a text map or a GridSpec, got {type(m).__name__}")
        if m in PRESETS:
            return PRESETS[m]
        if "\n" not in m and len(m) > 2 and all(c.isalnum() or c in "-_" for c in m) and "S" not in m:
            raise GridError(f"unknown preset {m!r}; presets: {', '.join(PRESETS)}")
        return GridSpec.from_text(m)

    @property
    def methods(self) -> tuple[str, ...]:
        return ("mac", "vanilla") if self.method == "both" else (self.method,)

    # -- (de)serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = asdict(self)
        d["seeds"] = list(self.seeds)
        if isinstance(self.map, GridSpec):
            d["map"] = self.map.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict, notes: list[str] | None = None) -> TrainConfig:
        """The config `to_dict` wrote. A field the dict lacks (it was saved before the field existed) takes
        its default; with a `notes` list, one note per such field is appended to it."""
        if not isinstance(d, dict):
            raise ConfigError("config: expected a JSON object")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown field (known: {', '.join(sorted(names))})")
        if notes is not None:
            defaults = cls()
            for f in fields(cls):
                if f.name not in d:
                    default = getattr(defaults, f.name)
                    notes.append(
                        f"{f.name}: not in the saved config (saved before this setting existed); "
                        f"its default {default!r} is used"
                    )
        d = dict(d)
        if isinstance(d.get("map"), dict):
            try:
                d["map"] = GridSpec.from_dict(d["map"])
            except GridError as e:
                raise ConfigError(f"map: {e}") from None
        if "seeds" in d and isinstance(d["seeds"], list):
            d["seeds"] = tuple(d["seeds"])
        return cls(**d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_json(cls, text: str, notes: list[str] | None = None) -> TrainConfig:
        """The config `to_json` wrote (older files too: see `from_dict` for `notes`)."""
        try:
            return cls.from_dict(json.loads(text), notes)
        except json.JSONDecodeError as e:
            raise ConfigError(f"config: not valid JSON ({e})") from None

    def replace(self, **changes) -> TrainConfig:
        return replace(self, **changes)


@cache
def _help(cls) -> dict[str, str]:
    docs = {}
    for c in reversed(cls.__mro__):  # a subclass's docstring wins (TrainConfig's `method` has 'both')
        if c is not object:
            docs.update(field_docs(c))
    return {k: " ".join(v.split()) for k, v in docs.items()}


def _choice(name, value, allowed):
    if value not in allowed:
        raise ConfigError(f"{name}: must be one of {', '.join(map(repr, allowed))}, got {value!r}")


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"{name}: must be a finite number > 0, got {value!r}")


def _step(name, value):
    rule = "0 (MAC's step sizes) or in (0, 1000]" if name == "lr_vanilla" else "in (0, 1000]"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{name}: must be a number {rule}, got {value!r}")
    if not (0 < value <= 1000):
        raise ConfigError(f"{name}: must be {rule}, got {value!r}")


def _integer(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name}: must be a whole number, got {value!r}")
    if not (lo <= value <= hi):
        raise ConfigError(f"{name}: must be between {lo:,} and {hi:,}, got {value:,}")
