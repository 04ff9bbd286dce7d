"""Paper & theory and Home under AppTest."""

import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS


@pytest.fixture
def at(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    at.switch_page("app_pages/theory.py").run()
    assert not at.exception
    return at


def test_renders_algorithm_tables_and_typos(at):
    assert at.title[0].value == "Paper & theory"
    latex = "\n".join(x.value for x in at.latex)
    assert r"\theta_{t+1}=\theta_t+\alpha_t\,h_t^{MLMC}" in latex
    assert r"\omega_t+\beta_t\,g_t^{MLMC}" in latex
    text = "\n".join(m.value for m in at.markdown)
    assert "This work (MAC)" in text and "Õ(τ_mix² · ε⁻²)" in text  # Table 1
    assert "877,192" in "\n".join(c.value for c in at.caption)  # hyper-parameters
    assert "| 0.005 | 0.005 | 0.005 | 10×10 | T_max = 16 |" in text
    assert "α_t" in text and "TD(0)" in text  # the typo table


@pytest.mark.parametrize("key, grid", [("fig1a", "paper-6x6"), ("fig1b", "paper-10x10")])
def test_experiment_buttons_open_train(at, key, grid):
    at.button(key=f"open_{key}").click().run()
    assert not at.exception
    assert at.session_state["grid_spec"] == PRESETS[grid]
    assert at.title[0].value == "Train & compare"


def test_home_renders_with_links(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    assert not at.exception
    assert at.title[0].value == "MAC Lab"
    pages = {"lessons", "grid_builder", "train", "mlmc", "mixing", "findings", "theory"}
    assert {p.proto.page for p in at.get("page_link")} == pages  # every page but Home itself
