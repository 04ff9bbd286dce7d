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


def _hand_table(ends: dict[int, int], finals: dict[int, float], metric: str = "J", start: float = 0.0) -> dict:
    """MAC seeds with records at 0 (value `start`) and at ends[seed] (value finals[seed])."""
    rows = {"method": [], "seed": [], "samples": [], metric: []}
    for seed, end in ends.items():
        for x, y in ((0, start), (end, finals[seed])):
            rows["method"].append("mac")
            rows["seed"].append(seed)
            rows["samples"].append(x)
            rows[metric].append(y)
    return {k: np.array(v, dtype=object if k == "method" else float) for k, v in rows.items()}


def _bands(fig) -> list:
    return [t for t in fig.data if t.fill == "toself"]


def test_the_j_band_stays_between_the_least_j_and_j_star():
    # three seeds that end near J* = 0.1 and start spread around 0: the plain t band leaves [0, J*] at both ends
    table = _hand_table({0: 1000, 1: 1000, 2: 1000}, {0: 0.098, 1: 0.1, 2: 0.1})
    table["J"][table["samples"] == 0] = [0.0, 0.004, 0.0]
    table["mean_reward"] = table["J"].copy()
    _, _, lo, hi, _ = figures.seed_band(table, "mac", "J")
    assert hi[-1] > 0.1 and lo[0] < 0  # the case is one a plain band gets wrong
    (band,) = _bands(figures.learning_figure(table, 0.1, j_min=0.0))
    assert min(band.y) >= 0.0 and max(band.y) <= 0.1
    assert max(band.y) == 0.1 and min(band.y) == 0.0  # clipped, not dropped
    (band,) = _bands(figures.learning_figure(table, 0.1, j_min=0.002))  # J_min > 0: the floor is J_min
    assert min(band.y) == 0.002


def test_the_mean_is_drawn_only_where_every_seed_has_got_to():
    # seed 0 ran 6 samples past the others: its last record alone must not be the mean's last point
    table = _hand_table({0: 1006, 1: 1000, 2: 1000}, {0: 0.04, 1: 0.043, 2: 0.043})
    x, mean, lo, hi, n = figures.seed_band(table, "mac", "J")
    assert x[-1] == 1000 and np.all(n == 3)
    assert mean[-1] == pytest.approx((0.04 * 1000 / 1006 + 0.043 + 0.043) / 3)
    table["mean_reward"] = table["J"].copy()
    for trace in figures.learning_figure(table, 0.1).data:
        assert max(trace.x) == 1000, trace.name
    # a run that stopped early (diverged) does not hold the others back: it drops out past its last record
    table = _hand_table({0: 1000, 1: 1000, 2: 500}, {0: 0.04, 1: 0.043, 2: 0.02})
    x, _, _, _, n = figures.seed_band(table, "mac", "J")
    assert x[-1] == 500 and np.all(n == 3)
    x, _, _, _, n = figures.seed_band(table, "mac", "J", stopped={("mac", 2)})
    assert x[-1] == 1000 and np.all(n[x <= 500] == 3) and np.all(n[x > 500] == 2)


def test_log_axis_bands_stop_at_the_smallest_value_shown_and_norms_at_zero():
    # ‖∇J‖ of 1e-3, 0.1 and 1 at the end: the t band's lower edge is far below 0
    table = _hand_table({0: 1000, 1: 1000, 2: 1000}, {0: 1e-3, 1: 0.1, 2: 1.0}, "grad_norm", start=0.5)
    table["grad_norm"][table["samples"] == 0] = [0.5, 0.2, 0.9]
    for metric in ("J", "eta", "mean_reward", "critic_error", "tau_mix"):
        table[metric] = table["grad_norm"].copy()
    x, mean, lo, _, _ = figures.seed_band(table, "mac", "grad_norm")
    assert lo[-1] < 0
    fig = figures.metrics_panel(table)
    by_axis = {t.yaxis: t for t in _bands(fig)}
    assert min(by_axis["y"].y) == pytest.approx(1e-3)  # ‖∇J‖ (log): the smallest value recorded
    assert min(by_axis["y3"].y) == pytest.approx(1e-3)  # τ_mix (log)
    assert min(by_axis["y2"].y) == 0.0  # critic error (linear): a norm, never below 0
    assert min(by_axis["y4"].y) < 0  # η_t is an estimate: its band is the plain t band
    assert fig.layout.yaxis.type == "log" and min(fig.layout.yaxis.tickvals) <= 1e-3


def test_every_band_has_its_methods_colour_with_transparency(trained):
    t = trained.table()
    rgb = {m: figures._rgb(c) for m, c in figures.COLORS.items()}
    assert all(c in figures.OKABE_ITO for c in figures.COLORS.values())
    bands = _bands(figures.learning_figure(t, trained.j_star)) + _bands(figures.metrics_panel(t))
    assert len(bands) == 2 + 2 * 4  # J, and ‖∇J‖, critic error, τ_mix and η per method
    for band in bands:
        method = "mac" if band.name.startswith(figures.LABELS["mac"]) else "vanilla"
        want = "rgba({},{},{},0.18)".format(*rgb[method])
        assert band.fillcolor == want and band.line.color == want and band.mode == "lines", band.name


def test_bands_of_a_real_run_stay_in_range_and_means_end_where_every_seed_is(trained):
    t = trained.table()
    j_min, j_star = trained.j_min, trained.j_star
    fig = figures.learning_figure(t, j_star, j_min=j_min)
    for band in _bands(fig):
        assert j_min <= min(band.y) and max(band.y) <= j_star
    ends = {
        m: min(t["samples"][(t["method"] == m) & (t["seed"] == s)][-1] for s in (0, 1, 2)) for m in ("mac", "vanilla")
    }
    lines = [tr for tr in fig.data if tr.mode == "lines" and tr.fill != "toself"]
    assert len(lines) == 4  # J and the running mean reward, per method
    for trace in lines:
        method = "mac" if trace.name.startswith(figures.LABELS["mac"]) else "vanilla"
        assert max(trace.x) == ends[method], trace.name
