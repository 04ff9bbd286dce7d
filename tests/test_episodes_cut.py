"""The *episodes* formulation's threat to validity (REPRODUCTION.md): a rollout cut where its episode ends and
averaged over the samples it has makes every rollout longer than one sample collapse on `study.CUT_PROBE`'s grid,
and weighting a cut rollout's samples 1/N each avoids it. The runs of the probe, with its numbers."""

import numpy as np
import pytest

from mac_core.experiments import study
from mac_core.experiments.sweep import config_map
from mac_core.learning import learners
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.truth import exact

P = study.CUT_PROBE


def _config(method: str, **kw) -> TrainConfig:
    lr = P["lr"]
    return TrainConfig(
        map=config_map(P["map"]),
        method=method,
        lr_actor=lr,
        lr_critic=lr,
        lr_reward=lr,
        optimizer="sgd",
        episode_length=P["episode_length"],
        seeds=P["seeds"],
        budget=P["budget"],
        record_points=20,
        **kw,
    )


def _final_ratios(cfg: TrainConfig) -> list[float]:
    """Each seed's J/J* at the end of the budget (the compiled learner)."""
    tr = Trainer(cfg)
    while not tr.done:
        tr.advance(P["budget"])
    return [r.records.columns["J"][-1] / tr.j_star for r in tr.runs]


def test_under_episodes_every_rollout_longer_than_one_sample_collapses_and_one_sample_learns():
    for method, kw in (("vanilla", {"vanilla_rollout": 2}), ("vanilla", {"vanilla_rollout": 4}), ("mac", {"t_max": 4})):
        ratios = _final_ratios(_config(method, **kw))
        assert max(ratios) < 0.01, (method, kw, ratios)
    assert min(_final_ratios(_config("vanilla", vanilla_rollout=1))) > 0.95
    # without episodes nothing is cut, and the same rollouts learn
    for method, kw in (("vanilla", {"vanilla_rollout": 2}), ("mac", {"t_max": 4})):
        cfg = _config(method, **kw).replace(episode_length=0)
        assert min(_final_ratios(cfg)) > 0.95, (method, kw)


@pytest.mark.slow
def test_a_cut_rollout_whose_samples_keep_the_weight_one_over_n_learns(monkeypatch):
    """The readable learner with a cut rollout's n samples weighted 1/N (not 1/n): vanilla N 2 learns where the
    authors' averaging collapses. (`fixed_weights` is what `learners.iteration` gives a vanilla rollout, full
    or cut.)"""
    n_full = 2
    monkeypatch.setattr(learners, "fixed_weights", lambda n: np.full(n, 1.0 / n_full))
    tr = Trainer(_config("vanilla", vanilla_rollout=n_full))
    for run in tr.runs:
        learners.run(tr.mdp, run.cfg, tr.phi, run.state, P["budget"], 10**9)
        j = tr.recorder(run.state.theta, run.state.omega, False, exact.TAU_CAP)[0]
        assert j / tr.j_star > 0.95, run.seed


@pytest.mark.slow
def test_mac_learns_under_episodes_when_the_goal_cuts_no_rollout(monkeypatch):
    """The readable learner with episodes that end at their time-out alone (`env_step` never says the episode
    ended; the goal still sends the chain to S): MAC with T_max 4 learns where the goal's cut collapses it."""
    step = learners.env_step
    monkeypatch.setattr(learners, "env_step", lambda *a: (*step(*a)[:2], False))
    tr = Trainer(_config("mac", t_max=4))
    for run in tr.runs:
        learners.run(tr.mdp, run.cfg, tr.phi, run.state, P["budget"], 10**9)
        j = tr.recorder(run.state.theta, run.state.omega, False, exact.TAU_CAP)[0]
        assert j / tr.j_star > 0.95, run.seed


def test_the_findings_page_and_reproduction_md_say_it(app_path):
    from streamlit.testing.v1 import AppTest

    from mac_core.presentation import study_report

    text = study_report.episodes_cut()
    assert f"On {P['map']} (episodes of {P['episode_length']}, SGD at {P['lr']:g}" in text
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.switch_page("app_pages/findings.py").run()
    assert not at.exception, at.exception
    assert any(box.value == text for box in at.info)
    assert "- " + text[:60] in study_report.reproduction(study.read_findings()).replace("\n  ", " ")
