"""The caps that protect a shared host (`mac_core.serving.limits`): read from MACLAB_* variables, bounded by the
built-in ceilings, applied by the pages (widget bounds, configs, links, uploads)."""

from __future__ import annotations

import dataclasses
import logging
import pathlib

import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS, GridError
from mac_core.learning.config import MAX_BUDGET, MAX_RECORD_POINTS, MAX_SEEDS, ConfigError, TrainConfig
from mac_core.model.grid import MAX_SIZE, empty_grid
from mac_core.serving.limits import ENV, Limits


def test_defaults_are_the_ceilings():
    lim = Limits.from_env({})
    assert (lim.grid_side, lim.budget, lim.seeds, lim.record_points) == (
        MAX_SIZE,
        MAX_BUDGET,
        MAX_SEEDS,
        MAX_RECORD_POINTS,
    )
    assert lim.upload_kb == 200 and lim.trainings >= 1
    assert set(ENV) == {f.name for f in dataclasses.fields(Limits)}
    assert all(var.startswith("MACLAB_") for var in ENV.values()), ENV  # one naming scheme for a host


def test_the_training_slots_variable():
    assert Limits.from_env({"MACLAB_TRAINING_SLOTS": "3"}).slots == 3
    assert Limits.from_env({}).slots == Limits().slots >= 1  # the cores less one, at least 1


def test_a_host_lowers_caps_with_environment_variables(caplog):
    env = {
        "MACLAB_MAX_BUDGET": "5e7",
        "MACLAB_MAX_SEEDS": "3",
        "MACLAB_MAX_GRID_SIDE": "12",
        "MACLAB_MAX_RECORD_POINTS": "1_000",
        "MACLAB_MAX_UPLOAD_KB": "50",
        "MACLAB_MAX_TRAININGS": "4",
    }
    lim = Limits.from_env(env)
    assert lim == Limits(grid_side=12, budget=50_000_000, seeds=3, record_points=1000, upload_kb=50, trainings=4)
    with caplog.at_level(logging.WARNING):
        odd = Limits.from_env({"MACLAB_MAX_BUDGET": "lots", "MACLAB_MAX_SEEDS": "0", "MACLAB_MAX_GRID_SIDE": "500"})
    assert odd.budget == MAX_BUDGET and odd.seeds == MAX_SEEDS and odd.grid_side == MAX_SIZE  # ignored / lowered
    assert "MACLAB_MAX_BUDGET" in caplog.text and "MACLAB_MAX_SEEDS" in caplog.text and "ceiling" in caplog.text


def test_limits_are_frozen_and_validated():
    lim = Limits()
    with pytest.raises(dataclasses.FrozenInstanceError):
        lim.budget = 5
    with pytest.raises(ValueError, match="seeds"):
        Limits(seeds=MAX_SEEDS + 1)


def test_checks_name_the_setting_and_the_variable():
    lim = Limits(budget=1_000_000, seeds=2, record_points=100, grid_side=10)
    with pytest.raises(ConfigError, match=r"^budget: .*at most 1,000,000 .*MACLAB_MAX_BUDGET"):
        lim.check_config(TrainConfig(budget=2_000_000))
    with pytest.raises(ConfigError, match=r"^seeds: .*at most 2 seeds"):
        lim.check_config(TrainConfig(seeds=(0, 1, 2), budget=1000))
    with pytest.raises(ConfigError, match=r"^map: .*12×12.*MACLAB_MAX_GRID_SIDE"):
        lim.check_config(TrainConfig(map=empty_grid(12), budget=1000, seeds=(0,), record_points=20))
    with pytest.raises(GridError, match="at most 10×10"):
        lim.check_grid(PRESETS["bottleneck"])
    ok = lim.clamp(TrainConfig())
    assert lim.check_config(ok) is ok and ok.budget == 1_000_000 and ok.seeds == (0, 1)


def test_the_train_page_reads_the_caps_once_per_session(app_path, monkeypatch):
    monkeypatch.setenv("MACLAB_MAX_BUDGET", "2000000")
    monkeypatch.setenv("MACLAB_MAX_SEEDS", "3")
    at = AppTest.from_file(app_path, default_timeout=60).run()
    at.switch_page("app_pages/train.py").run()
    assert not at.exception
    # defaults lowered to the caps; the widgets stop there
    assert at.session_state["budget"] == 2_000_000 and at.session_state["seeds"] == 3
    for key, over, says in (("budget", 2_000_001, "outside 1,000 to 2,000,000"), ("seeds", 4, "outside 1 to 3")):
        kept = at.session_state[key]
        at.number_input(key=key).set_value(over).run()
        assert at.session_state[key] == kept and any(says in w.value for w in at.warning)
    assert "On this server: at most 2,000,000 (its host sets MACLAB_MAX_BUDGET)" in at.number_input(key="budget").help
    assert "On this server" not in at.number_input(key="record_points").help
    # read once: a change of the environment does not reach a running session
    monkeypatch.setenv("MACLAB_MAX_BUDGET", "1000000000")
    at.number_input(key="budget").set_value(3_000_000).run()
    assert at.session_state["budget"] == 2_000_000 and any("outside 1,000 to 2,000,000" in w.value for w in at.warning)


def _session(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.query_params.update({"map": "paper-6x6", "seeds": "1", "budget": "1000000000"})
    at.run()
    at.switch_page("app_pages/train.py").run()
    at.select_slider(key="speed").set_value("5 it/s").run()
    return at


def _press(at, key):
    next(b for b in at.button if b.key == key).click().run()
    assert not at.exception, at.exception


def test_a_session_over_the_servers_training_cap_is_told_to_wait(app_path, monkeypatch):
    from ui.training import training_slots

    busy = training_slots().trainings  # the one server object every session shares (other tests' workers too)
    monkeypatch.setenv("MACLAB_MAX_TRAININGS", str(busy + 1))
    a, b = _session(app_path), _session(app_path)
    _press(a, "train_start")
    assert a.session_state["worker"].running
    _press(b, "train_start")
    assert any("MACLAB_MAX_TRAININGS" in w.value and "again in a moment" in w.value for w in b.warning)
    assert b.session_state["worker"] is None if "worker" in b.session_state else True
    assert a.session_state["worker"].running  # the running one is untouched
    _press(a, "train_pause")
    _press(b, "train_start")  # a place is free now
    assert b.session_state["worker"].running and not any("MACLAB_MAX_TRAININGS" in w.value for w in b.warning)
    b.session_state["worker"].stop()


def test_one_whole_number_reader_for_host_variables_and_links():
    from mac_core.serving.limits import whole_number

    assert [whole_number(t) for t in ("16", " 1_000_000 ", "50,000,000", "5e7")] == [16, 10**6, 5 * 10**7, 5 * 10**7]
    for bad in ("abc", "1500.5", "inf", "nan", "", "1e400"):
        with pytest.raises(ValueError, match="is not a whole number"):
            whole_number(bad)


def test_the_docs_caps_table_is_the_one_the_code_writes():
    from mac_core.serving.limits import CAPS, Limits, caps_markdown

    assert set(CAPS) == {f.name for f in __import__("dataclasses").fields(Limits)}
    doc = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "serving.md").read_text(encoding="utf-8")
    assert caps_markdown() in doc, "docs/serving.md's caps table is stale: paste limits.caps_markdown() there"
