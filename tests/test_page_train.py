import time

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS


def _open(app_path, query=None):
    at = AppTest.from_file(app_path, default_timeout=60)
    if query:
        at.query_params.update(query)
    at.run()
    at.switch_page("app_pages/train.py").run()
    assert not at.exception, at.exception
    return at


def _button(at, key):
    return next(b for b in at.button if b.key == key)


def _stop(at):
    w = at.session_state["worker"] if "worker" in at.session_state else None
    if w is not None:
        w.stop()


def test_renders_with_documented_controls(app_path):
    at = _open(app_path)
    keys = {w.key for w in [*at.select_slider, *at.number_input, *at.radio, *at.selectbox]}
    assert {"t_max", "lr_actor", "lr_critic", "lr_reward", "seeds", "budget", "method", "mlmc_variant", "speed"} <= keys
    for w in [*at.select_slider, *at.number_input, *at.selectbox]:
        assert w.help, f"{w.key} has no help text"
    assert at.session_state["t_max"] == 16


def test_step_advances_exactly_one_iteration_and_reset_clears(app_path):
    at = _open(app_path)
    at.number_input(key="seeds").set_value(2).run()
    _button(at, "train_step").click().run()
    assert not at.exception
    tr = at.session_state["trainer"]
    assert [r.state.t for r in tr.runs] == [1, 1, 1, 1]
    _button(at, "train_step").click().run()
    assert [r.state.t for r in tr.runs] == [2, 2, 2, 2]
    _button(at, "train_reset").click().run()
    assert at.session_state["trainer"] is None


def test_train_advances_and_pause_stops(app_path):
    at = _open(app_path)
    at.number_input(key="budget").set_value(2_000_000).run()
    _button(at, "train_start").click().run()
    assert not at.exception
    tr = at.session_state["trainer"]
    deadline = time.monotonic() + 30
    while tr.samples() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert tr.samples() > 0
    _button(at, "train_pause").click().run()
    s = tr.samples()
    time.sleep(0.3)
    assert tr.samples() == s
    _stop(at)


def _links(at) -> dict:
    """Each download link's key -> its URL."""
    return {e.proto.id.rsplit("-", 1)[-1]: e.proto.url for e in at.get("link_button")}


def test_a_run_that_finishes_within_its_train_click_is_drawn_finished(app_path, monkeypatch):
    """A budget the first chunk reaches: the click's own run ends it, and the buttons are those of a finished run
    (no poller would redraw them: the readout was drawn finished)."""
    from ui import training

    monkeypatch.setattr(training, "FIRST_CHUNK_WAIT", 60.0)
    at = _open(app_path, {"map": "paper-6x6", "t_max": "8", "seeds": "1", "budget": "1000"})
    _button(at, "train_start").click().run()
    assert at.session_state["trainer"].done and not at.session_state["worker"].running
    assert _button(at, "train_start").label == "Train a fresh run"
    assert "finished" in at.session_state["live_feed"].snapshot(0.0)["readout"]["text"]


def test_downloads_are_links_to_the_route_while_training_and_paused(app_path):
    """The results and the report are links to the server's download route (`ui.downloads`), under the session's
    feed token, alike while training and paused: no file is made for the page, no download reruns it. The
    config goes with the page (a few hundred bytes) and does not rerun it either."""
    at = _open(app_path)
    at.number_input(key="budget").set_value(50_000_000).run()
    _button(at, "train_step").click().run()
    token = at.session_state["live_feed"].token
    expected = {
        "dl_csv": f"/download?token={token}&file=results",
        "download_report": f"/download?token={token}&file=report",
    }
    assert _links(at) == expected
    (config,) = at.download_button
    assert config.key == "dl_config" and config.proto.url and config.proto.ignore_rerun
    _button(at, "train_start").click().run()
    assert at.session_state["worker"].running
    assert _links(at) == expected
    _button(at, "train_pause").click().run()
    assert _links(at) == expected
    _button(at, "train_reset").click().run()
    assert _links(at) == {}
    _stop(at)


def test_changes_during_a_run_apply_on_reset(app_path):
    at = _open(app_path)
    _button(at, "train_step").click().run()
    at.select_slider(key="t_max").set_value(32).run()
    assert at.session_state["trainer"].config.t_max == 16
    assert any("apply on **Reset**" in i.value and "T_max 16 → 32" in i.value for i in at.info)


def test_config_lives_in_the_url(app_path):
    at = _open(app_path, {"t_max": "8", "lr_actor": "0.01", "map": "paper-6x6"})
    assert at.session_state["t_max"] == 8 and at.session_state["lr_actor"] == 0.01
    assert at.session_state["grid_spec"] == PRESETS["paper-6x6"]
    at.select_slider(key="t_max").set_value(32).run()
    assert at.query_params["t_max"] == ["32"] or at.query_params["t_max"] == "32"


@pytest.mark.parametrize("query", [{"t_max": "7"}, {"t_max": "abc"}, {"map": "S#G"}, {"lr_actor": "-1"}])
def test_bad_url_falls_back_to_defaults_with_a_notice(app_path, query):
    at = _open(app_path, query)
    assert at.session_state["t_max"] == 16
    assert any("could not be used" in w.value for w in at.warning)


def test_leaving_the_page_and_coming_back_keeps_the_settings(app_path):
    at = _open(app_path)
    at.select_slider(key="t_max").set_value(64).run()
    at.switch_page("app_pages/home.py").run()
    at.switch_page("app_pages/train.py").run()
    assert not at.exception, at.exception
    assert at.select_slider(key="t_max").value == 64


def test_paper_preset_applies_the_paper_protocol(app_path):
    at = _open(app_path)
    at.session_state["train_preset"] = "fig1a"
    at.run()
    assert not at.exception
    assert at.session_state["t_max"] == 8 and at.session_state["lr_actor"] == 0.01
    assert at.session_state["mlmc_variant"] == "reference-code" and at.session_state["record_points"] == 200


def test_the_url_the_page_writes_opens_the_same_experiment():
    from mac_core import GridSpec
    from mac_core.learning.config import TrainConfig
    from mac_core.serving.links import config_from_query, config_to_query

    spec = GridSpec.from_text("S..\n.#.\n..G", slip=0.1)
    cfg = TrainConfig(map=spec, t_max=32, lr_actor=0.02, seeds=(0, 1, 2), record_points=20, budget=12_345)
    back, back_spec, notice = config_from_query(config_to_query(cfg, spec))
    assert notice == [] and back_spec == spec
    assert back.replace(map=spec) == cfg


def test_big_grid_with_few_record_points_says_how_many_are_recorded(app_path):
    from mac_core.model.grid import empty_grid

    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.session_state["grid_spec"] = empty_grid(20)
    at.switch_page("app_pages/train.py").run()
    at.number_input(key="record_points").set_value(20).run()
    assert not at.exception, at.exception
    assert any(
        "399 states" in c.value and "20 times per run, τ_mix (dense matrix powers) 10 of them" in c.value
        for c in at.caption
    )
    at.session_state["grid_spec"] = empty_grid(60)
    at.switch_page("app_pages/train.py").run()
    assert not at.exception, at.exception
    assert any("3599 states" in c.value and "20 times per run, τ_mix not at all" in c.value for c in at.caption)


# -- the verdict, one sample count, Train after a finished run -----------------------------------------
def _finished_run(app_path):
    at = _open(app_path, {"map": "paper-6x6", "t_max": "8", "budget": "4000", "seeds": "3"})
    _button(at, "train_start").click().run()
    tr = at.session_state["trainer"]
    deadline = time.monotonic() + 60
    while not tr.done and time.monotonic() < deadline:
        time.sleep(0.05)
    _stop(at)
    at.run()
    assert not at.exception, at.exception
    return at, tr


def _markdown(at) -> str:
    return "\n".join(m.value for m in at.markdown)


def test_the_verdict_is_shown_and_kept_after_the_run(app_path):
    from mac_core.experiments import verdict
    from mac_core.presentation import figures

    at, tr = _finished_run(app_path)
    v = verdict.verdict(tr.table(), tr.j_star, set(), tr.j_min)
    text = _markdown(at)
    assert f"Verdict at 4,000 samples per run: {v.sentence}." in text
    verdict_md = next(m for m in at.markdown if "Verdict at" in m.value)
    assert verdict_md.help.startswith(verdict.RULE)  # then the glossary's definitions of its symbols
    for m, e in v.estimates.items():
        assert e.n_seeds == 3 and f"{figures.LABELS[m]}: J/J* = {e.text()}" in text
        assert tr.j_min / tr.j_star <= e.low < e.mean < e.high <= 1


def test_each_seeds_value_is_shown_under_the_verdict(app_path):
    from mac_core.experiments import verdict
    from mac_core.presentation import report

    at, tr = _finished_run(app_path)
    v = verdict.verdict(tr.table(), tr.j_star, set(), tr.j_min)
    values = [m.value for m in at.markdown]
    i = next(k for k, x in enumerate(values) if x.startswith("**Verdict at"))
    assert values[i + 2] == report.seed_markdown(v)  # after the verdict and its estimates, in its container
    t = tr.table()
    for (method, seed), value in v.seeds.items():  # each seed's J/J* at 4,000 samples, read off its records
        sel = (t["method"] == method) & (t["seed"] == seed)
        assert value == pytest.approx(np.interp(4000, t["samples"][sel], t["J"][sel]) / tr.j_star, rel=1e-12)
        assert f" {value:.3f} " in values[i + 2]


def test_one_sample_count_per_run_with_separators(app_path):
    at, tr = _finished_run(app_path)
    from app_charts import readout

    shown = readout(at)
    counts = [m for m in shown["metrics"] if "samples" in m["label"] and "samples/s" not in m["label"]]
    assert [(m["label"], m["value"]) for m in counts] == [("samples per run", "4,000")]
    assert shown["text"].startswith("4,000 of 4,000 samples per run"), shown["text"]
    assert shown["fraction"] == 1.0 and shown["text"].endswith(" — finished")


def test_train_after_a_finished_run_starts_a_fresh_one(app_path):
    at, tr = _finished_run(app_path)
    train = _button(at, "train_start")
    assert train.label == "Train a fresh run"
    train.click().run()
    assert not at.exception, at.exception
    fresh = at.session_state["trainer"]
    assert fresh is not tr
    assert any("this is a fresh run" in i.value for i in at.info)
    _stop(at)


def test_protocol_box_sets_the_protocols_fields(app_path):
    at = _open(app_path)
    at.selectbox(key="protocol").set_value("authors-code").run()
    assert not at.exception, at.exception
    ss = at.session_state
    assert (ss["optimizer"], ss["mlmc_variant"], ss["episode_length"]) == ("adagrad-mac", "reference-code", 200)
    assert ss["lr_actor"] == 0.005  # the paper's step size on its 10×10 grid (the default grid)
    assert any("protocol: **authors-code**" in c.value for c in at.caption)
    at.selectbox(key="optimizer").set_value("sgd").run()
    assert any("protocol: **custom**" in c.value for c in at.caption)


def test_formulation_controls_reach_the_trainer_and_the_url(app_path):
    at = _open(app_path)
    at.radio(key="rollout_start").set_value("restart").run()
    at.number_input(key="episode_length").set_value(200).run()
    at.select_slider(key="lr_vanilla").set_value(0.05).run()
    assert not at.exception, at.exception
    q = {k: (v[0] if isinstance(v, list) else v) for k, v in at.query_params.items()}
    assert (q["rollout_start"], q["episode_length"], q["lr_vanilla"]) == ("restart", "200", "0.05")
    _button(at, "train_step").click().run()
    tr = at.session_state["trainer"]
    cfgs = {r.method: r.cfg for r in tr.runs}
    assert cfgs["mac"].rollout_start == "restart" and cfgs["vanilla"].episode_length == 200
    assert cfgs["vanilla"].step_sizes == (0.05,) * 3 and cfgs["mac"].step_sizes[0] == at.session_state["lr_actor"]
    # a link with those settings opens them
    at2 = _open(app_path, {"rollout_start": "restart", "episode_length": "200", "lr_vanilla": "0.05"})
    assert (at2.session_state["rollout_start"], at2.session_state["episode_length"]) == ("restart", 200)


def test_a_grid_with_no_positive_reward_shows_a_verdict_on_j(app_path):
    from mac_core import GridSpec

    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    at.session_state["grid_spec"] = GridSpec.from_text("S..\n.H.\n..G", goal_reward=0.0, trap_reward=-1.0)
    at.switch_page("app_pages/train.py").run()
    _button(at, "train_step").click().run()
    assert not at.exception, at.exception
    assert "Verdict at" in _markdown(at) and "MAC: J = " in _markdown(at)


# -- redraws under load: figures reused for a while, charts slowed in proportion to the trainings -------------


def _feed(monkeypatch, clock, tr=None, trainings: int = 0):
    from mac_core.serving.slots import TrainingSlots
    from ui import live_feed

    monkeypatch.setattr(live_feed.time, "monotonic", lambda: clock[0])
    slots = TrainingSlots(2)
    for _ in range(trainings):
        slots.join(object())
    return live_feed.LiveFeed(tr, {}, lambda: slots)


def test_a_cached_figure_is_rebuilt_when_its_data_moved_and_it_is_old_enough(monkeypatch):
    clock = [100.0]
    feed = _feed(monkeypatch, clock)
    builds = []

    def build(tag):
        builds.append(tag)
        return tag

    assert feed.cached("J", 1, lambda: build("v1"), min_age=2.0) == ("v1", 100.0)
    assert feed.cached("J", 1, lambda: build("again"))[0] == "v1"  # same data: never rebuilt
    clock[0] += 1.0
    assert feed.cached("J", 2, lambda: build("v2"), min_age=2.0)[0] == "v1"  # moved, but the figure is 1 s old
    assert feed.cached("J", 2, lambda: build("v2")) == ("v2", 101.0)  # no minimum age (paused): rebuilt at once
    clock[0] += 2.0
    assert feed.cached("J", 3, lambda: build("v3"), min_age=2.0)[0] == "v3"  # 2 s old: rebuilt
    assert feed.cached("J", 4, lambda: build("v4"), keep_any=True)[0] == "v3"  # kept whatever its key
    assert builds == ["v1", "v2", "v3"]


def test_the_charts_slow_in_proportion_to_the_trainings_per_slot_and_the_readout_less():
    from mac_core.serving.slots import TrainingSlots
    from ui.live_feed import Pace

    slots = TrainingSlots(2)
    seen, workers = [], []
    for n in (1, 2, 4, 10):
        while len(workers) < n:
            workers.append(object())
            slots.join(workers[-1])
        pace = Pace.of(slots)
        seen.append((n, pace.redraw, pace.charts, pace.progress_period(), bool(pace.sharing)))
    assert seen == [
        (1, 1.0, 1.0, 0.2, False),
        (2, 1.0, 1.0, 0.2, False),
        (4, 1.0, 2.0, 0.2, True),
        (10, 2.5, 5.0, 0.5, True),
    ]
    assert Pace.of(slots).sharing == ", 10 trainings taking turns on 2 cores"
    assert Pace(1.0, 1.0).far_from(Pace(1.0, 2.5)) and not Pace(1.0, 1.0).far_from(Pace(1.0, 1.9))


def test_the_table_and_the_main_chart_follow_every_new_record(monkeypatch):
    """The main chart is keyed by the records' version, and the table it is drawn from is rebuilt for every new
    record, so a figure kept never stands for records it does not hold."""
    from types import SimpleNamespace

    from mac_core.learning.records import Records

    run = SimpleNamespace(records=Records(), method="mac", seed=0, stop_reason="", state=SimpleNamespace(t=0))
    run.records.columns["samples"].append(1)
    tr = SimpleNamespace(
        runs=[run], table=lambda: {"points": len(run.records.columns["samples"])}, config=SimpleNamespace(methods=())
    )
    clock = [100.0]
    feed = _feed(monkeypatch, clock, tr)
    from ui.live_feed import records_version

    v1 = records_version(tr)
    assert feed.table() == {"points": 1} and feed.charts()["chart_J"].version == v1
    run.records.columns["samples"].append(2)  # a new record
    clock[0] += 0.01
    v2 = records_version(tr)
    assert feed.table() == {"points": 2} and v2 != v1 and feed.charts()["chart_J"].version == v2


# -- the live charts: the core's figures, sent whole to a chart that stays mounted ---------------------------


def test_the_live_charts_carry_the_cores_figures_under_fixed_keys(app_path):
    """Each live chart is the figure mac_core builds (the one the report and the CLI use), sent as plotly's
    JSON under a fixed element key, so the browser updates the chart in place; hover is on once paused."""
    import json

    from app_charts import live_charts

    from mac_core.presentation import figures
    from mac_core.presentation import grid_figures as gridviz
    from mac_core.truth import exact

    at = _open(app_path)
    at.number_input(key="seeds").set_value(2).run()
    _button(at, "train_step").click().run()
    _button(at, "train_step").click().run()
    assert not at.exception, at.exception
    charts = live_charts(at)
    live = {"chart_J", "chart_metrics", "chart_rollouts", "grid_mac", "grid_vanilla"}
    assert set(charts) == live | {"step_grid_mac", "step_grid_vanilla"}, set(charts)  # and the Step box's grids
    tr = at.session_state["trainer"]
    J = figures.learning_figure(tr.table(), tr.j_star, j_min=tr.j_min, stopped=set())
    assert charts["chart_J"] == json.loads(J.to_json())
    assert charts["chart_metrics"] == json.loads(figures.metrics_panel(tr.table(), columns=2, stopped=set()).to_json())
    run = next(r for r in tr.runs if r.method == "mac" and r.seed == 0)
    policy = gridviz.policy_figure(
        tr.mdp, exact.softmax(run.state.theta), title="MAC (seed 0): policy π_θ", path=None, path_name="last rollout"
    )
    assert charts["grid_mac"] == json.loads(policy.to_json())
    sent = {el.key: json.loads(el.proto.json) for el in at.get("bidi_component") if el.key in charts}
    assert all(d["config"]["staticPlot"] is False for d in sent.values())  # paused: hover and zoom
    assert all(d["plotly"].endswith("/plotly.min.js") for d in sent.values())
