"""MAC Lab core: grid MDPs, exact average-reward diagnostics, MAC and vanilla actor-critic (headless)."""

from . import exact
from .exact import softmax
from .grid import PRESETS, GridError, GridSpec
from .mdp import TabularMDP

__all__ = [
    "GridError",
    "GridSpec",
    "PRESETS",
    "TabularMDP",
    "exact",
    "softmax",
]
