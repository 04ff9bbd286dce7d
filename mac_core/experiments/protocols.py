"""The paper's experiments and the named protocols: the one place the paper's settings are written.

`paper_config("fig1a")` is Figure 1(a)'s TrainConfig; `protocol_config(config, "fair")` applies a protocol's
settings to any config. The Train page, the Paper & theory page, the CLI, the sweep and the study read them here.
"""

from __future__ import annotations

from mac_core.learning.config import ConfigError, TrainConfig
from mac_core.learning.estimators import default_vanilla_rollout

PAPER_EXPERIMENTS = {
    "fig1a": dict(map="paper-6x6", t_max=8, lr_actor=0.01, lr_critic=0.01, lr_reward=0.01, budget=3_000_000),
    "fig1b": dict(map="paper-10x10", t_max=16, lr_actor=0.005, lr_critic=0.005, lr_reward=0.005, budget=4_000_000),
}
"""The paper's Figure 1 protocol (its appendix table): 5 seeds, MAC vs vanilla on the same sample budget,
MAC levels as the authors' code drew them (average rollout 3.43 for T_max 8, 4.27 for 16)."""
PAPER_COMMON = dict(
    method="both", mlmc_variant="reference-code", seeds=(0, 1, 2, 3, 4), record_points=200, tau_points=20
)
"""What the paper's two experiments share."""
PAPER_FIGURES = {"fig1a": "Figure 1(a)", "fig1b": "Figure 1(b)"}
"""The figure of the paper each experiment reproduces."""


def paper_config(name: str, **overrides) -> TrainConfig:
    """The TrainConfig of one of the paper's experiments ('fig1a' or 'fig1b')."""
    return TrainConfig(**{**PAPER_COMMON, **PAPER_EXPERIMENTS[name], **overrides})


PROTOCOLS = {
    "paper": dict(mlmc_variant="paper", optimizer="sgd", schedule="constant", lr_vanilla=0.0),
    "authors-code": dict(
        mlmc_variant="reference-code", optimizer="adagrad-mac", schedule="constant", lr_vanilla=0.0, episode_length=200
    ),
    "fair": dict(mlmc_variant="paper", optimizer="sgd", schedule="constant"),
}
"""Named protocols, the settings that differ between them (the rest of a config is the experiment's):

- `paper`: Algorithm 1 as written: the unbiased level rule, plain SGD at constant step sizes, one step size
  for both methods (the paper's table: 0.01 on 6×6, 0.005 on 10×10), vanilla N below MAC's mean rollout.
- `authors-code`: as the authors' code ran it: levels redrawn until 2^J ≤ T_max, AdaGrad for MAC and SGD for
  vanilla, episodes of 200 samples that restart at S. Approximated: tabular softmax actor and tabular critic
  instead of their small MLPs on (row, col, goal row, goal col); the average-reward tracker steps on the
  MLMC-combined f like the other estimates (theirs is an exponential average of rollout-mean rewards).
- `fair`: one optimiser and schedule for both (SGD, constant); each method (and each T_max or N) gets its own
  best step size (`lr_vanilla` for vanilla in a side-by-side run), chosen by the sweep on tuning seeds from
  one grid of values, then reported on fresh seeds (`python -m mac_core sweep --protocol fair`).
"""
PAPER_STEP = {e["map"]: e["lr_actor"] for e in PAPER_EXPERIMENTS.values()}
"""The paper's step size (all three) on its two grids."""
PAPER_GRIDS = {
    e["map"]: (e["t_max"], default_vanilla_rollout(e["t_max"], PAPER_COMMON["mlmc_variant"]), e["budget"])
    for e in PAPER_EXPERIMENTS.values()
}
"""grid -> (T_max, vanilla N, budget) of the paper's two experiments (N: the largest integer below MAC's mean
rollout length, 3 and 4)."""


def protocol_config(config: TrainConfig, protocol: str) -> TrainConfig:
    """`config` with a protocol's settings (and the paper's step size on the paper's grids for `paper` and
    `authors-code`)."""
    if protocol not in PROTOCOLS:
        raise ConfigError(f"protocol: must be one of {', '.join(map(repr, PROTOCOLS))}, got {protocol!r}")
    changes = dict(PROTOCOLS[protocol])
    lr = PAPER_STEP.get(config.map) if isinstance(config.map, str) else None
    if protocol != "fair" and lr is not None:
        changes.update(lr_actor=lr, lr_critic=lr, lr_reward=lr)
    return config.replace(**changes)


def protocol_of(config: TrainConfig) -> str:
    """The name of the protocol whose settings `config` has ('paper' before 'fair'), or 'custom'."""
    for name, settings in PROTOCOLS.items():
        if all(getattr(config, k) == v for k, v in settings.items()):
            return name
    return "custom"
