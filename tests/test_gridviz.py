"""Figures of grids, the mixing helpers behind the Mixing explorer, and field docs."""

import numpy as np
import plotly.graph_objects as go
import pytest

from mac_core import PRESETS, GridSpec, TabularMDP
from mac_core.experiments import mixing as mx
from mac_core.field_help import field_docs
from mac_core.model.grid import empty_grid
from mac_core.presentation import grid_figures as gv
from mac_core.truth import exact


def _click_layer(fig):
    layers = [t for t in fig.data if isinstance(t, go.Scatter) and t.customdata is not None and len(t.customdata)]
    assert len(layers) == 1
    return layers[0]


def test_grid_figure_has_one_clickable_point_per_cell_with_row_col():
    spec = PRESETS["two-rooms"]
    fig = gv.grid_figure(spec)
    layer = _click_layer(fig)
    n_r, n_c = spec.shape
    assert len(layer.x) == n_r * n_c
    cd = np.asarray(layer.customdata)
    assert set(map(tuple, cd)) == {(r, c) for r in range(n_r) for c in range(n_c)}
    # x is the column, y the row, and the point sits on its own cell
    assert np.array_equal(np.asarray(layer.x), cd[:, 1]) and np.array_equal(np.asarray(layer.y), cd[:, 0])
    assert fig.layout.yaxis.range[0] > fig.layout.yaxis.range[1]  # row 0 on top
    assert fig.layout.yaxis.scaleanchor == "x"
    assert fig.layout.xaxis.title.text and fig.layout.yaxis.title.text
    assert fig.layout.hoverdistance == -1  # a click anywhere in a cell reaches its centre


def test_grid_figure_colours_cells_by_kind_and_has_a_key():
    spec = GridSpec.from_text("S.#\nH~G")
    fig = gv.grid_figure(spec, clickable=False)
    heat = fig.data[0]
    z = np.asarray(heat.z)
    codes = {ch: z[r, c] for r, row in enumerate(spec.rows) for c, ch in enumerate(row)}
    assert len(set(codes.values())) == 6  # six kinds, six colours
    names = {t.name for t in fig.data if t.showlegend}
    assert {"wall (#)", "start (S)", "goal (G)", "trap (H)", "sticky (~)"} <= names


def test_grid_figure_accepts_an_mdp_and_a_path():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    path = mx.shortest_path_cells(mdp.grid)
    fig = gv.grid_figure(mdp, path=path)
    line = [t for t in fig.data if t.name == "shortest path"][0]
    assert list(zip(line.y, line.x, strict=True)) == path
    fig = gv.grid_figure(mdp, path=[mdp.start_state, mdp.start_state + 1])
    assert [t for t in fig.data if t.name == "shortest path"]


def test_policy_value_visitation_figures():
    mdp = TabularMDP.from_grid(PRESETS["four-rooms"])
    pi = mx.sharpened_policy(mdp, 3.0)
    fig = gv.policy_figure(mdp, pi, "π")
    assert fig.layout.title.text == "π"
    V, _ = exact.differential_values(mdp, pi)
    vf = gv.value_figure(mdp, V, "V", colorbar_title="V(s)")
    assert _value_layer(vf).colorbar.title.text == "V(s)"
    assert _value_layer(vf).zmid == 0.0  # V has both signs: diverging scale
    counts = np.arange(mdp.n_states, dtype=float)
    assert _value_layer(gv.visitation_figure(mdp, counts)).colorbar.title.text


def _value_layer(fig):
    (layer,) = [t for t in fig.data if isinstance(t, go.Heatmap) and t.showscale is not False]
    return layer


def _badges(fig) -> dict:
    """{name: (colour, cells as (row, col), letters)} of the S and G badges of a learner's grid."""
    out = {}
    for t in fig.data:
        if t.name in gv.MARKED.values():
            cells = [(round(y), round(x)) for x, y in zip(t.x, t.y, strict=True)]  # a badge lies in its cell
            out[t.name] = (t.marker.color, cells, list(t.text))
    return out


@pytest.mark.parametrize("projector", [False, True])
def test_every_learners_grid_marks_s_and_g_in_distinct_colours(projector):
    """Policy, critic value and visits: a lettered badge on S and on G, S blue and G green, also in projector
    mode (Okabe–Ito); the policy's muted cells keep their kinds' colours apart (they map to one palette colour
    each, not both to the palette's light blue)."""
    from mac_core.presentation.figures import OKABE_ITO, projector_figure

    mdp = TabularMDP.from_grid(PRESETS["two-rooms"])
    pi = exact.uniform_policy(mdp)
    rows = mdp.grid.rows
    start = [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == "S"]
    goals = [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch == "G"]
    for fig in (
        gv.policy_figure(mdp, pi),
        gv.value_figure(mdp, np.linspace(-1, 1, mdp.n_states)),
        gv.visitation_figure(mdp, np.arange(mdp.n_states, dtype=float)),
    ):
        fig = projector_figure(fig) if projector else fig
        badges = _badges(fig)
        s_color, s_cells, s_text = badges["start (S)"]
        g_color, g_cells, g_text = badges["goal (G)"]
        assert s_cells == start and g_cells == goals
        assert s_text == ["<b>S</b>"] and set(g_text) == {"<b>G</b>"}
        assert s_color != g_color
        if projector:
            assert s_color == "#0072B2" and g_color == "#009E73" and {s_color, g_color} <= set(OKABE_ITO)
    fig = gv.policy_figure(mdp, pi)
    heat = (projector_figure(fig) if projector else fig).data[0]  # the muted cells under the arrows
    scale = [c for _, c in heat.colorscale[::2]]  # one colour per kind, in gv._KIND_CHARS order
    s_fill, g_fill = scale[gv._KIND_CHARS.index("S")], scale[gv._KIND_CHARS.index("G")]
    assert s_fill != g_fill
    if projector:
        assert s_fill.startswith("rgba(0,114,178,") and g_fill.startswith("rgba(0,158,115,")


def test_figures_are_fast_on_30x30():
    import time

    mdp = TabularMDP.from_grid(empty_grid(30))
    pi = exact.uniform_policy(mdp)
    t0 = time.perf_counter()
    gv.grid_figure(mdp)
    gv.policy_figure(mdp, pi)
    gv.value_figure(mdp, np.zeros(mdp.n_states))
    assert time.perf_counter() - t0 < 5.0


def test_tv_figure_labels_and_tau_markers():
    fig = gv.tv_figure([("a", np.arange(5), np.linspace(1, 0, 5))], taus={"a": 3})
    assert fig.layout.xaxis.title.text == "t (steps)"
    assert "TV" in fig.layout.yaxis.title.text
    assert any(len(t.x) == 1 and t.x[0] == 3 for t in fig.data)


def test_greedy_policy_reproduces_design_sanity_numbers():
    """docs/design.md §2: on 10×10, sharpening toward the shortest path gives τ_mix 128 at β=4, ≈847 at β=6."""
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    assert mx.beta_sweep(mdp, [0])[0].tau == 64
    assert mx.beta_sweep(mdp, [4])[0].tau == 128
    assert (
        mx.beta_sweep(mdp, [6])[0].tau == 846
    )  # docs/design.md §2: 846, not 847; float64 powering: TV(846) = 0.249934
    # and on this grid the greedy action is the one RVI finds optimal
    _, opt = exact.optimal_average_reward(mdp)
    greedy = mx.greedy_actions(mdp)
    reach = mdp.reachable & (mdp.kinds != "G")
    assert np.array_equal(opt.argmax(axis=1)[reach], greedy[reach])


def test_goal_distances_avoid_walls_and_traps():
    spec = GridSpec.from_text("S.H\n.#.\n..G")
    d = mx.goal_distances(spec)
    assert d[2, 2] == 0 and d[0, 0] == 4 and np.isinf(d[1, 1]) and np.isinf(d[0, 2])
    assert len(mx.shortest_path_cells(spec)) == spec.shortest_path() + 1


def test_rollout_bias_matches_brute_force_and_tends_to_zero():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    pi = mx.sharpened_policy(mdp, 1.0)
    n, mean, J = mx.rollout_bias(mdp, pi, 400)
    P, r = exact.policy_chain(mdp, pi)
    mu, acc = mdp.initial.copy(), []
    for _ in range(10):
        acc.append(mu @ r)
        mu = mu @ P
    assert np.allclose(mean[:10], np.cumsum(acc) / np.arange(1, 11))
    assert abs(mean[-1] - J) < abs(mean[50] - J)
    # large N: bias ≈ |V(s0)| / N (the sum of the transient)
    V, _ = exact.differential_values(mdp, pi)
    n, mean, J = mx.rollout_bias(mdp, pi, 5000)
    assert abs(mean[-1] - J) * 5000 == pytest.approx(abs(V[mdp.start_state]), rel=0.02)


def test_occupancy_bias_matches_brute_force():
    mdp = TabularMDP.from_grid(PRESETS["bottleneck"])
    pi = mx.sharpened_policy(mdp, 2.0)
    ns, b = mx.occupancy_bias(mdp, pi, 48)
    P, _ = exact.policy_chain(mdp, pi)
    reach = mdp.reachable
    P = P[np.ix_(reach, reach)]
    d = exact.stationary_distribution(mdp, pi)[reach]
    C, M, brute = np.zeros_like(P), np.eye(len(d)), {}
    for t in range(48):
        C += M
        M = M @ P
        brute[t + 1] = 0.5 * np.abs(C / (t + 1) - d).sum(axis=1).max()
    assert list(ns[:6]) == [1, 2, 3, 4, 6, 8]
    assert np.allclose(b, [brute[k] for k in ns], atol=1e-5)


def test_slower_mixing_grid_needs_longer_rollouts():
    fast = TabularMDP.from_grid(PRESETS["paper-6x6"])
    slow = TabularMDP.from_grid(PRESETS["four-rooms"])
    need = []
    for mdp in (fast, slow):
        ns, b = mx.occupancy_bias(mdp, exact.uniform_policy(mdp), 8192)
        need.append(ns[np.argmax(b <= 0.05)])
    assert need[1] > 4 * need[0]
    ns = np.array([1, 2, 4, 8, 16])
    assert mx.rollout_length_for(ns, np.array([0.5, 0.2, 0.04, 0.06, 0.01]), 0.05) == 16
    assert mx.rollout_length_for(ns[:2], np.array([0.5, 0.2]), 0.05) is None
    assert mx.rollout_length_for(ns[:2], np.array([0.01, 0.02]), 0.05) == 1


def test_slip_speeds_up_a_sharp_policy_and_leaves_uniform_alone():
    spec = PRESETS["paper-10x10"]
    sharp = mx.slip_sweep(spec, [0.0, 0.3], beta=4.0)
    assert sharp[1].tau < sharp[0].tau
    flat = mx.slip_sweep(spec, [0.0, 0.3], beta=0.0)
    assert flat[0].tau == flat[1].tau


def test_grid_facts_on_paper_grid():
    f = mx.grid_facts(PRESETS["paper-6x6"])
    assert f.n_states == 36 and f.shortest_path == 10
    assert f.J_star == pytest.approx(0.1) and f.tau_uniform == 23
    assert f.J_uniform == pytest.approx(0.004697, abs=1e-6)
    assert f.tv[0] > 0.9 and f.tv[-1] < 0.25


def test_field_docs_reads_the_docstrings_under_dataclass_fields():
    docs = field_docs(GridSpec)
    assert docs["slip"].startswith("Probability in [0, 1]")
    assert set(docs) >= {"rows", "slip", "goal_reward", "trap_reward", "stick"}
    assert field_docs(int) == {}
