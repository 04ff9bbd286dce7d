"""What the pages say is true and readable: notation defined and rendered, notices in the controls' words,
positions counted as on the axes, no lesson of their own on Home, the falls-then-climbs of τ_mix."""

import json
import re

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS, GridError, GridSpec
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
