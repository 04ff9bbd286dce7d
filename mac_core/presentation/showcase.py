"""The Home page's two experiments, side by side: MAC winning (every rollout from S) and the two tying (the
paper's formulation). Each is one of lesson 3's experiments, so its numbers are the lesson's calibration on ten
other seeds (`lessons.calibration`); the Home buttons open it in Train & compare and start it.
"""

from __future__ import annotations

from dataclasses import dataclass

from mac_core.learning import estimators
from mac_core.learning.config import TrainConfig

from . import lessons


@dataclass(frozen=True)
class Showcase:
    key: str
    """The Home button's key is `home_<key>`."""
    button: str
    title: str
    calibration: str
    """The name of its lesson-3 experiment (a key of `lessons.CLAIM_CONFIGS`)."""
    expected: str
    """The verdict it reaches on its own seeds at its budget: "mac" or "none"."""

    @property
    def config(self) -> TrainConfig:
        return dict(lessons.CLAIM_CONFIGS)[self.calibration]

    def text(self) -> str:
        """What Home says of it: the setting, why, and the calibration's finals (mean over its ten seeds)."""
        cfg = self.config
        d = cfg.grid_spec().shortest_path()
        n = cfg.learner("vanilla").rollout
        cal = lessons.calibration(self.calibration)
        mac, van = (float(cal.final[m].mean()) for m in ("mac", "vanilla"))
        longest = estimators.max_rollout(cfg.t_max)
        one_in = round(1 / float(estimators.level_probabilities(cfg.mlmc_variant, cfg.t_max)[-1]))
        finals = (
            f"On {len(cal.config.seeds)} other seeds MAC ends at {mac:.2g} J* and vanilla at {van:.2g} J* "
            f"({cfg.budget:,} samples per run)."
        )
        if cfg.rollout_start == "restart":
            return (
                f"{cfg.grid_spec().name}, every rollout from S. The goal is {d} steps from S: vanilla's fixed "
                f"{n}-sample rollouts never reach it, so it never sees a reward; one MAC rollout in {one_in} is "
                f"{longest} samples long (T_max {cfg.t_max}) and does. {finals}"
            )
        return (
            f"{cfg.grid_spec().name}, the paper's formulation: each rollout starts where the last one ended. "
            f"Vanilla's {n}-sample rollouts still walk the whole chain over time and pass the goal, {d} steps from "
            f"S, so both see the rewards. {finals}"
        )


WIN = Showcase("win", "See MAC win", "MAC wins: every rollout from S", "restart-6", "mac")
TIE = Showcase("tie", "See them tie", "They tie: the paper's formulation", "continue-6", "none")
SHOWCASES = (WIN, TIE)
