"""What the pages say is true and readable: notation defined and rendered, every symbol in the glossary and
defined where it is printed, notices in the controls' words, positions counted as on the axes, no lesson of
their own on Home, the falls-then-climbs of τ_mix."""

import json
import pathlib
import re

import numpy as np
import pytest
from page_text import printed
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS, GridError, GridSpec
from mac_core import glossary as G
from mac_core.learning.config import TrainConfig
from mac_core.presentation import grid_figures as gv
from ui import training as tu


def _page(app_path, page, **state):
    at = AppTest.from_file(app_path, default_timeout=120)
    for k, v in state.items():
        at.session_state[k] = v
    at.run()
    at.switch_page(page).run()
    assert not at.exception
    return at


def _text(at) -> str:
    return "\n".join([m.value for m in at.markdown] + [c.value for c in at.caption] + [i.value for i in at.info])


def _outside_math(text: str) -> str:
    return re.sub(r"\$[^$]*\$", "", text)


@pytest.mark.parametrize("page", ["app_pages/mlmc.py", "app_pages/theory.py", "app_pages/mixing.py"])
def test_no_raw_tex_and_the_level_is_j(app_path, page):
    text = _text(_page(app_path, page))
    plain = _outside_math(text)
    assert "\\n" not in plain, f"a literal backslash-n on {page}"
    for raw in ("l^{", "2^{", "^{j", "j_{", "ᴶ", "l⁰"):
        assert raw not in plain, f"raw notation {raw!r} on {page}"
    for level_as_J in ("J ~ Geom", "2^J", "level J ", "J_t ~"):
        assert level_as_J not in plain, f"the level is written J on {page}: {level_as_J!r}"


def test_mlmc_lab_defines_its_symbols(app_path):
    text = _text(_page(app_path, "app_pages/mlmc.py"))
    assert "Write $l^j$ for the average of the first $2^j$ terms" in text
    assert "$l^0 = h_0$" in text and r"$j_{\max} = \lfloor\log_2 T_{\max}\rfloor$" in text


def test_the_level_law_chart_names_the_level_j():
    from mac_core.learning import estimators
    from mac_core.presentation import figures

    fig = figures.level_figure(8, estimators.level_probabilities("paper", 8), np.array([1, 1, 2, 3, 4]), "paper")
    assert fig.layout.title.text.startswith("Level j ~ Geom(1/2)")
    assert fig.data[0].name == "exact P(level = j)"


def test_pending_changes_use_the_controls_names():
    a = TrainConfig()
    b = a.replace(t_max=32, budget=1_000_000, seeds=(0, 1), lr_actor=0.01)
    changes = tu.pending_changes(a, b)
    assert "T_max 16 → 32" in changes
    assert "Sample budget per run 10,000,000 → 1,000,000" in changes
    assert "Seeds 5 → 2" in changes and "Actor step size α 0.005 → 0.01" in changes
    joined = "; ".join(changes)
    assert not [f for f in ("t_max", "lr_actor", "record_points", "mlmc_variant") if f in joined]


def test_a_bad_link_names_the_setting_as_the_page_does(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.query_params.update({"t_max": "12"})
    at.run()
    at.switch_page("app_pages/train.py").run()
    notice = " ".join(w.value for w in at.warning)
    assert (
        "(T_max): must be a power of two" in notice
    )  # the field as the page names it (its code name may stand beside)


def test_grid_errors_count_rows_and_columns_as_the_axes_do():
    with pytest.raises(GridError) as e:
        GridSpec.from_text("S...\n....\n.x.G")
    assert "row 2, column 1" in str(e.value)
    fig = gv.grid_figure(PRESETS["paper-6x6"])
    assert list(fig.layout.yaxis.ticktext[:3]) == ["0", "1", "2"]  # the axes count from 0 as well
    assert list(fig.layout.xaxis.ticktext[:3]) == ["0", "1", "2"]


def test_home_points_at_lesson_1_and_keeps_no_lesson_of_its_own(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    assert not at.exception
    text = _text(at)
    assert "first lesson" not in text.lower() and "60 seconds" not in text
    assert "the slower its chain mixes" not in text
    at.session_state["lesson_at"] = (1, 3)
    at.button(key="home_lesson1").click().run()
    assert at.title[0].value == "Lessons"
    assert at.subheader[0].value.startswith("Step 1 of ")
    assert at.selectbox(key="lesson_select").value == 0


@pytest.mark.parametrize("grid", ["paper-6x6", "paper-10x10"])
def test_mixing_explorer_intro_matches_its_chart(app_path, grid):
    """The intro says τ_mix first falls, then climbs, on an open grid: the page's own chart shows it."""
    at = _page(app_path, "app_pages/mixing.py")
    at.selectbox(key="mix_grid").set_value(grid).run()
    assert "first **falls**" in _text(at) and "then **climbs**" in _text(at)
    chart = next(c for c in at.get("plotly_chart") if "mix_tau_beta" in c.proto.id)
    taus = json.loads(chart.proto.spec)["data"][0]["y"]
    low = int(np.argmin(taus))
    assert 0 < low < len(taus) - 1 and taus[-1] > taus[0]
    assert np.all(np.diff(taus[: low + 1]) < 0) and np.all(np.diff(taus[low:]) > 0)  # down, then up


def test_mlmc_lab_says_when_rollouts_from_s_see_little_reward(app_path):
    at = _page(app_path, "app_pages/mlmc.py")
    at.radio(key="lab_start").set_value("start")
    at.select_slider(key="lab_tmax").set_value(16)
    at.select_slider(key="lab_n").set_value(250).run()
    at.button(key="lab_run_button").click().run()
    assert any("never reach the goal" in i.value and "0% of J" in i.value for i in at.info)
    at.radio(key="lab_policy").set_value("sharpened")
    at.select_slider(key="lab_tmax").set_value(256).run()
    at.button(key="lab_run_button").click().run()
    assert not any("never reach the goal" in i.value for i in at.info)


def test_no_help_text_says_sharper_always_mixes_slower(app_path):
    at = _page(app_path, "app_pages/mlmc.py")
    helps = " ".join(w.help or "" for w in [*at.slider, *at.radio, *at.select_slider])
    assert "mixes more slowly" not in helps and "first falls, then climbs" in helps


def test_mixing_explorer_sharp_policy_needs_shorter_rollouts_as_its_caption_says(app_path):
    """Caption: 'A = B = paper-10x10 with β = 0 and β = 6: τ_mix grows 13×, yet the sharp policy needs shorter'."""
    at = _page(app_path, "app_pages/mixing.py")
    caption = next(c.value for c in at.caption if "τ_mix grows" in c.value)
    factor = int(re.search(r"τ_mix grows (\d+)×", caption).group(1))
    assert "*shorter*" in caption
    at.selectbox(key="bias_grid_a").set_value("paper-10x10")
    at.selectbox(key="bias_grid_b").set_value("paper-10x10")
    at.number_input(key="bias_beta_b").set_value(6.0)
    for tol in (0.01, 0.05, 0.2):
        at.select_slider(key="bias_tol").set_value(tol).run()
        text = "\n".join(m.value for m in at.markdown)
        need = [int(x) for x in re.findall(r"needs N ≈ (\d+)", text)]
        taus = [int(x) for x in re.findall(r"\(τ_mix (\d+)\) needs", text)]
        assert len(taus) == 2 and round(taus[1] / taus[0]) == factor  # the growth the caption states
        assert len(need) == 2 and need[1] < need[0], (tol, need)


# -- the glossary: every symbol printed is defined, and defined where it is printed ---------------------------
APP = str(pathlib.Path(__file__).resolve().parents[1] / "app_script.py")
PAGES = {
    "app_pages/home.py": None,
    "app_pages/grid_builder.py": None,
    "app_pages/train.py": "train_step",  # after one Step: the verdict, the charts, the learners' grids
    "app_pages/mlmc.py": "lab_run_button",  # after one comparison: its charts and table
    "app_pages/mixing.py": None,
    "app_pages/theory.py": None,
    "app_pages/findings.py": None,
    "app_pages/lessons.py": None,
}
HELPED = ("markdown", "caption", "latex", "subheader", "metric")
"""The elements that show help text beside them."""


@pytest.fixture(scope="module")
def shown():
    out = {}
    for page, button in PAGES.items():
        at = AppTest.from_file(APP, default_timeout=300).run()
        if page != "app_pages/home.py":
            at.switch_page(page).run()
        if button:
            next(b for b in at.button if b.key == button).click().run()
        assert not at.exception, (page, at.exception)
        out[page] = printed(at)
    return out


def _missing_definitions(items) -> list[str]:
    out = []
    for p in items:
        if p.kind in HELPED and p.text != G.glossary_markdown():  # the sidebar's Symbols box defines them all
            for t in G.terms_in(p.text, latex=p.kind == "latex"):
                if f"**{t.symbol}**" not in p.help:
                    out.append(f"{p.kind} {p.text[:50]!r}: {t.symbol}")
    return out


def test_every_symbol_the_pages_print_is_in_the_glossary(shown):
    missing = {
        page: sorted({s for p in items for s in G.undefined(p.text, latex=p.kind == "latex")})
        for page, items in shown.items()
    }
    assert {page: m for page, m in missing.items() if m} == {}
    assert sum(len(items) for items in shown.values()) > 300  # the pages were read (charts and all)


def test_every_symbol_the_lessons_print_is_in_the_glossary():
    from mac_core.presentation.lessons import LESSONS

    missing = set()
    for lesson in LESSONS:
        for text in (lesson.title, lesson.goal, *(x for s in lesson.steps for x in (s.title, s.setup, s.watch))):
            missing |= set(G.undefined(text))
    assert missing == set()


@pytest.mark.parametrize("page", list(PAGES))
def test_where_a_page_prints_a_symbol_its_help_defines_it(shown, page):
    assert _missing_definitions(shown[page]) == []
    assert any(p.kind in HELPED and G.terms_in(p.text) for p in shown[page]) or page.endswith("lessons.py")


def test_every_lesson_step_defines_its_symbols_where_it_prints_them():
    from mac_core.presentation.lessons import LESSONS

    for i, lesson in enumerate(LESSONS):
        for k in range(len(lesson.steps)):
            at = AppTest.from_file(APP, default_timeout=120)
            at.session_state["lesson_at"] = (i, k)
            at.run()
            at.switch_page("app_pages/lessons.py").run()
            assert not at.exception
            assert _missing_definitions(printed(at)) == [], (i, k)


def test_the_sidebar_lists_the_whole_glossary(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    box = next(e for e in at.sidebar.expander if e.label == "Symbols")
    text = "\n".join(m.value for m in box.markdown)
    for t in (*G.TERMS, *G.PHRASES):
        assert f"**{t.symbol}**: {t.meaning}" in text


def test_the_reader_finds_symbols_the_glossary_lacks():
    assert G.undefined("ξ_t rises, κ falls, and Z* is the best") == ["ξ_t", "κ", "Z*"]
    assert G.undefined(r"$\xi_{t+1} = \kappa$", latex=False) == ["ξ_t+1", "κ"]
    assert G.undefined(r"\lambda_{\max}", latex=True) == ["λ_max"]
    # defined ones, as the pages write them: index subscripts, LaTeX, norms, stars
    assert G.undefined(r"θ_t, $\eta_{t+1}$, $l_t^{j_t}$, ‖Pᵗ(s,·) − d‖_TV, J*, $\tau_{mix}$ and N") == []
    assert G.symbols_in("max_s ‖Pᵗ(s,·) − d‖_TV") == ["max_s", "Pᵗ", "s", "d", "_TV"]
    # not symbols: words, emphasis, code, abbreviations, the setups A and B
    assert G.symbols_in("**Train** a *fresh* run, e.g. `mac_core` or eq. mlmc_2, setup A and B") == []


def test_each_symbol_is_defined_once():
    forms = [f for t in (*G.TERMS, *G.PHRASES) for f in (t.symbol, *t.forms)]
    assert len(forms) == len(set(forms))
    for symbol in ("d", "Pᵗ", "TV", "η", "J_t", "noise floor", "J*", "θ", "ω", "τ_mix", "T_max", "N", "∇J"):
        assert G.help_for(symbol) and f"**{symbol}**" in G.help_for(symbol), symbol
