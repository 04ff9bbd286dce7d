"""MAC Lab core: grid MDPs, exact average-reward diagnostics, MAC and vanilla actor-critic (headless)."""

from .learning.config import ConfigError, TrainConfig
from .learning.trainer import Results, Trainer, train
from .model import env
from .model.grid import PRESETS, GridError, GridSpec
from .model.mdp import TabularMDP
from .truth import exact
from .truth.exact import softmax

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
