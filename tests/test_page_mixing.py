"""Mixing explorer under AppTest."""

import pytest
from streamlit.testing.v1 import AppTest


@pytest.fixture
def at(app_path):
    at = AppTest.from_file(app_path, default_timeout=120).run()
    at.switch_page("app_pages/mixing.py").run()
    assert not at.exception
    return at


def _metric(at, label):
    return next(m.value for m in at.metric if m.label.startswith(label))


def test_renders_with_the_design_numbers(at):
    assert at.title[0].value == "Mixing explorer"
    assert _metric(at, "τ_mix(π_β)") == "128"  # 10×10, β = 4 (docs/design.md §2)
    assert _metric(at, "τ_mix uniform") == "64"
    assert not at.info  # small grid: sweeps computed without asking


def test_beta_changes_the_mixing_time(at):
    at.slider(key="beta").set_value(6.0).run()
    assert not at.exception
    assert abs(int(_metric(at, "τ_mix(π_β)")) - 847) <= 1
    at.slider(key="beta").set_value(0.0).run()
    assert _metric(at, "τ_mix(π_β)") == "64"


def test_grid_choice_and_bias_comparison(at):
    at.selectbox(key="mix_grid").set_value("paper-6x6").run()
    assert _metric(at, "τ_mix uniform") == "23"
    text = "\n".join(m.value for m in at.markdown)
    assert "needs N ≈ 384" in text and "needs N ≈ 3072" in text  # paper-6x6 vs four-rooms, uniform
    at.selectbox(key="bias_grid_b").set_value("paper-6x6").run()
    assert not at.exception


def test_large_grid_waits_for_the_toggle(app_path):
    from mac_core.model.grid import empty_grid

    at = AppTest.from_file(app_path, default_timeout=120)
    at.session_state["grid_spec"] = empty_grid(25)
    at.run()
    at.switch_page("app_pages/mixing.py").run()
    assert not at.exception
    assert any("Compute sweeps" in i.value for i in at.info)


def test_a_grid_over_900_states_says_the_explorer_stops_at_900(app_path):
    from mac_core.model.grid import empty_grid

    at = AppTest.from_file(app_path, default_timeout=60)
    at.session_state["grid_spec"] = empty_grid(60)
    at.run()
    at.switch_page("app_pages/mixing.py").run()
    assert not at.exception
    assert any("3,599 reachable states" in w.value and "up to 900" in w.value for w in at.warning)
    assert not at.metric  # nothing was computed
    at.selectbox(key="mix_grid").set_value("paper-10x10").run()
    assert not at.exception and not at.warning
