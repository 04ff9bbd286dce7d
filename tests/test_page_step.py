"""The Train page's Step box (`step_trace`): pressing Step shows, for each method, what that iteration did
in Algorithm 1's lines and symbols, with the numbers of the readable learner's replay of the Step."""

from __future__ import annotations

import numpy as np
from app_charts import live_charts
from streamlit.testing.v1 import AppTest

from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from ui import step_view

SYMBOLS = (
    "$j_t = ",
    "2^{j_t}",
    "\\delta_i = r_i - \\eta_t + \\phi(s_{i+1})^\\top\\omega_t - \\phi(s_i)^\\top\\omega_t",
    "$f_i = r_i - \\eta_t$",
    "$g_i = \\delta_i\\,\\phi(s_i)$",
    "$h_i = \\delta_i\\,\\nabla_\\theta \\log \\pi_{\\theta_t}(a_i|s_i)$",
    "l^0 + 2^{j}(l^{j} - l^{j-1})",
    "\\eta_{t+1} = \\eta_t + \\gamma_t f",
    "\\omega_{t+1} = \\Pi_{\\|\\omega\\| \\le R_\\omega}(\\omega_t + \\beta_t\\, g)",
    "\\theta_{t+1} = \\theta_t + \\alpha_t\\, h",
    "Line 3",
    "Lines 5–7",
    "Line 9",
    "Line 10",
)


def _open(app_path, trainer: Trainer | None = None, **controls) -> AppTest:
    at = AppTest.from_file(app_path, default_timeout=120)
    at.query_params.update({"map": "paper-6x6", "t_max": "8", "seeds": "2", **controls})
    at.run()
    at.switch_page("app_pages/train.py").run()
    if trainer is not None:
        at.session_state["trainer"] = trainer
    assert not at.exception, at.exception
    return at


def _step(at) -> AppTest:
    next(b for b in at.button if b.key == "train_step").click().run()
    assert not at.exception, at.exception
    return at


def _block(at, key: str):
    """The block with element key `key`, or None."""

    def walk(node):
        for child in getattr(node, "children", {}).values():
            if getattr(child, "key", None) == key:
                return child
            found = walk(child)
            if found is not None:
                return found
        return None

    return walk(at.main)


def _text(block) -> str:
    return "\n".join([m.value for m in block.markdown] + [c.value for c in block.caption])


def _traces(at) -> list:
    """Every run's trace of the session's last Step."""
    record = at.session_state[step_view.KEY][1]
    return [record.trace(*key) for key in record.keys]


def _trained(**kw) -> Trainer:
    """A paper-6x6 trainer a few thousand samples in (θ, ω, η away from 0), as the page would make it."""
    cfg = TrainConfig(map="paper-6x6", t_max=8, seeds=(0, 1), budget=10_000_000, record_points=500, **kw)
    tr = Trainer(cfg)
    tr.advance(5_000)
    return tr


def test_step_shows_each_methods_iteration_in_algorithm_1s_symbols(app_path):
    tr = _trained(lr_actor=0.05, lr_critic=0.05, lr_reward=0.05)
    at = _open(app_path, tr)
    assert _block(at, "step_trace") is None  # nothing to explain before a Step
    _step(at)
    box = _block(at, "step_trace")
    assert box is not None
    traces = _traces(at)
    assert len(traces) == 4 and all(x.matches for x in traces)
    text = _text(box)
    for symbol in SYMBOLS:
        assert symbol in text, symbol
    assert [t.label for t in box.tabs] == ["MAC, seed 0", "Vanilla AC, seed 0"]
    mac, van = (next(x for x in traces if (x.method, x.seed) == (m, 0)) for m in ("mac", "vanilla"))
    # the numbers are the trace's: the level and its probability, the estimate f, the new η
    v = step_view._v
    assert f"$j_t = {mac.level}$" in text
    assert f"P(j = {mac.level}) = 2^{{-{mac.level}}} = {v(mac.level_probability)}$" in text
    assert f"Vanilla AC rolls out a fixed $N = {van.n_drawn}$ samples" in text
    for x in (mac, van):
        f = f"({v(x.f)})" if x.f < 0 else v(x.f)
        line = f"\\eta_{{t+1}} = \\eta_t + \\gamma_t f = {v(x.eta)} + {v(x.gamma)} \\times {f} = {v(x.eta_next)}$"
        assert line in text
        np.testing.assert_array_equal(x.theta_next, next(r for r in tr.runs if r.method == x.method).state.theta)
    assert "it ends where the Trainer's compiled Step ended" in text
    for tab, x in zip(box.tabs, (mac, van), strict=True):  # the "nothing moves" note only where nothing moves
        still = not (x.delta.any() or x.f_terms.any())
        assert ("Every δᵢ and fᵢ is 0 here" in _text(tab)) == still
    # the rollout, sample by sample, and the updates at the states it visited
    rollout, visited = (d.value for d in box.tabs[0].dataframe)
    assert list(rollout.columns) == ["i", "sⁱ", "aⁱ", "rⁱ", "sⁱ⁺¹", "δᵢ", "wᵢ"]
    assert len(rollout) == mac.n
    assert list(rollout["δᵢ"]) == [v(d) for d in mac.delta] and list(rollout["wᵢ"]) == [v(w) for w in mac.weights]
    assert len(visited) == len(mac.visited)
    assert list(visited["ωₜ₊₁(s)"]) == [v(mac.omega_next[s]) for s in mac.visited]
    assert list(visited["Δθ(s,→)"]) == [v(mac.theta_next[s, 4] - mac.theta[s, 4]) for s in mac.visited]
    summary = box.dataframe[-1].value
    assert len(summary) == 4 and set(summary["seed"]) == {0, 1}


def test_the_rollouts_cells_are_drawn_on_the_grid(app_path):
    at = _step(_open(app_path))
    box = _block(at, "step_trace")
    traces = _traces(at)
    charts = live_charts(box)
    assert set(charts) == {"step_grid_mac", "step_grid_vanilla"}, set(charts)
    tr = at.session_state["trainer"]
    for x in traces:
        if x.seed != 0:
            continue
        fig = charts[f"step_grid_{x.method}"]
        assert fig["layout"]["title"]["text"].endswith("π_θt and this rollout's cells")
        path = next(d for d in fig["data"] if d.get("name", "").startswith("this rollout"))
        cells = [tuple(tr.mdp.coords[s]) for s in x.states]
        assert list(zip(path["y"], path["x"], strict=True)) == [(r, c) for r, c in cells]


def test_an_untrained_step_says_why_nothing_moves(app_path):
    at = _step(_open(app_path))
    traces = _traces(at)
    still = [x for x in traces if x.seed == 0 and not (x.delta.any() or x.f_terms.any())]
    assert still  # a fresh run has seen no reward
    assert "Every δᵢ and fᵢ is 0 here" in _text(_block(at, "step_trace"))


def test_the_box_follows_the_seed_chosen_and_goes_when_the_runs_move_on(app_path):
    at = _step(_open(app_path))
    at.selectbox(key="step_seed").set_value(1).run()
    box = _block(at, "step_trace")
    assert [t.label for t in box.tabs] == ["MAC, seed 1", "Vanilla AC, seed 1"]
    _step(at)
    assert "iteration t = 1 " in _block(at, "step_trace").expander[0].label
    next(b for b in at.button if b.key == "train_reset").click().run()
    assert _block(at, "step_trace") is None
    assert step_view.KEY not in at.session_state  # the record goes with the runs


def test_other_features_show_omega_by_component(app_path):
    tr = _trained(features="coords", lr_critic=0.05)
    at = _step(_open(app_path, tr, features="coords"))
    box = _block(at, "step_trace")
    _, visited, omega = (d.value for d in box.tabs[0].dataframe)
    mac = next(x for x in _traces(at) if (x.method, x.seed) == ("mac", 0))
    assert list(omega["component"]) == ["row", "column", "bias"]
    assert list(omega["ωₜ₊₁"]) == [step_view._v(w) for w in mac.omega_next]
    assert "φ(s)ᵀωₜ" in visited.columns
    assert "coords features: ω is shared by every state" in _text(box)


def test_a_long_step_replays_the_seed_shown_and_the_others_when_picked(app_path):
    at = _step(_open(app_path, seeds="3", vanilla_rollout="1024"))
    record = at.session_state[step_view.KEY][1]
    assert record.samples > step_view.REPLAY_ALL_UP_TO
    assert sorted(record.replayed) == [("mac", 0), ("vanilla", 0)]
    box = _block(at, "step_trace")
    assert len(box.dataframe[-1].value) == 2
    assert "replays a seed's runs when you pick it" in _text(box)
    at.selectbox(key="step_seed").set_value(2).run()
    assert sorted(record.replayed) == [("mac", 0), ("mac", 2), ("vanilla", 0), ("vanilla", 2)]
    summary = _block(at, "step_trace").dataframe[-1].value
    assert sorted(set(summary["seed"])) == [0, 2]
    assert all(record.trace(*key).matches for key in record.replayed)


def test_features_the_replay_does_not_know_get_a_message_not_a_traceback(app_path, monkeypatch):
    from mac_core.learning import trace

    def unknown(*args, **kwargs):
        raise KeyError("h")

    monkeypatch.setattr(step_view, "REPLAYED_FEATURES", ("coords",))  # as if tabular were a kind it does not know
    monkeypatch.setattr(trace, "trace_iteration", unknown)
    at = _step(_open(app_path))
    assert [r.state.t for r in at.session_state["trainer"].runs] == [1, 1, 1, 1]
    assert any("with tabular features it is not shown (the Step itself ran)" in i.value for i in at.info)
