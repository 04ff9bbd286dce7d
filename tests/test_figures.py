"""Figures are built without plotly's validation (for speed): check here that they are valid."""

import numpy as np
import plotly.graph_objects as go
import pytest

from mac_core import PRESETS, TabularMDP
from mac_core.experiments.mlmc_lab import sweep
from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.presentation import figures
from mac_core.presentation import grid_figures as gridviz
from mac_core.truth import exact


@pytest.fixture(scope="module")
def trained():
    tr = Trainer(TrainConfig(map="paper-6x6", t_max=8, seeds=(0, 1, 2), budget=20_000, record_points=20, tau_points=5))
    tr.advance(20_000)
    return tr


def _valid(fig):
    go.Figure(fig.to_dict())  # raises on any invalid property
    return fig


def test_training_figures_are_valid_and_labelled(trained):
    t = trained.table()
    for fig in [
        figures.learning_figure(t, trained.j_star),
        figures.rollout_histogram({"mac": trained.runs[0].state.rollout_counts}),
        figures.reproduce_figure(t, trained.j_star, "fig"),
    ]:
        d = _valid(fig).to_dict()["layout"]
        assert d["xaxis"]["title"]["text"] and d["yaxis"]["title"]["text"]
    panel = _valid(figures.metrics_panel(t)).to_dict()["layout"]
    for k in ("", "2", "3", "4"):
        assert panel["xaxis" + k]["title"]["text"] and panel["yaxis" + k]["title"]["text"]
    assert len(panel["annotations"]) == 4


def test_log_ticks_label_every_tick_in_full():
    t = figures.log_ticks([0.0012, 0.0017])
    assert len(t["tickvals"]) >= 3 and all("e" not in x for x in t["ticktext"])
    assert figures.log_ticks([23, 846, float("inf")])["ticktext"] == ["20", "50", "100", "200", "500", "1,000"]


def test_log_ticks_stay_few_and_distinct_over_many_decades():
    # ‖∇J‖ at step sizes 1 spans 8 decades: 1-2-5 ticks there (24 labels) overlapped into a solid column
    t = figures.log_ticks([9.7e-11, 4.5e-3])
    assert 3 <= len(t["tickvals"]) <= 7
    assert len(set(t["ticktext"])) == len(t["ticktext"])
    assert all("e" not in x for x in t["ticktext"])  # 10⁻⁸, not 1e-08
    assert np.all(np.diff(np.log10(t["tickvals"])) >= 1)


def test_a_log_line_chart_over_a_narrow_range_has_several_ticks():
    # the Mixing explorer's τ_mix against slip (42 … 90 steps) showed one tick with decades-only ticks
    fig = gridviz.line_figure([("τ", [0, 0.1, 0.5], [90.0, 60.0, 42.0])], "t", "slip", "τ_mix", log_y=True)
    y = _valid(fig).to_dict()["layout"]["yaxis"]
    assert len(y["tickvals"]) >= 3 and all(42 / 1.2 <= v <= 90 * 1.2 for v in y["tickvals"])


def test_seed_band_is_the_mean_with_a_t_interval():
    table = {
        "method": np.array(["mac"] * 6, dtype=object),
        "seed": np.array([0, 0, 1, 1, 2, 2]),
        "samples": np.array([0, 10, 0, 10, 0, 10]),
        "J": np.array([0.0, 1.0, 0.0, 2.0, 0.0, 3.0]),
    }
    x, mean, lo, hi, n = figures.seed_band(table, "mac", "J", points=3)
    assert list(x) == [0, 5, 10] and list(n) == [3, 3, 3]
    assert mean[-1] == pytest.approx(2.0)
    assert hi[-1] - mean[-1] == pytest.approx(4.303 * 1.0 / np.sqrt(3))


def test_grid_and_lab_figures_are_valid(trained):
    mdp = TabularMDP.from_grid(PRESETS["four-rooms"])
    pi = exact.uniform_policy(mdp)
    _valid(gridviz.grid_figure(PRESETS["four-rooms"]))
    _valid(gridviz.policy_figure(mdp, pi, path=[0, 1, 2]))
    _valid(gridviz.value_figure(mdp, exact.differential_values(mdp, pi)[0]))
    _valid(gridviz.visitation_figure(mdp, np.arange(mdp.n_states)))
    small = TabularMDP.from_grid(PRESETS["paper-6x6"])
    sw = sweep(small, np.zeros((36, 5)), ["paper", "fixed"], [2, 4], 50, seed=0)
    _valid(figures.lab_figure(sw, "grad_bias", "bias", "bias", noise=True))
    _valid(figures.level_figure(8, np.array([0.5, 0.25, 0.125]), np.array([1, 2, 4]), "paper"))
