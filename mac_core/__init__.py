"""MAC Lab core: grid MDPs, exact average-reward diagnostics, MAC and vanilla actor-critic (headless)."""

from . import env, exact
from .config import ConfigError, TrainConfig
from .exact import softmax
from .grid import PRESETS, GridError, GridSpec
from .mdp import TabularMDP
from .trainer import Results, Trainer, train

__all__ = [
    "ConfigError",
    "GridError",
    "GridSpec",
    "PRESETS",
    "Results",
    "TabularMDP",
    "TrainConfig",
    "Trainer",
    "env",
    "exact",
    "softmax",
    "train",
]
