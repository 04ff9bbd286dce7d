"""Number boxes that never hold one value and use another: a cleared or out-of-range box goes back to the
value in use and says so (the field, its range, that value), on every page; the ranges are the core's; the
Train page names the grid of the run on screen apart from the grid of the next run. What a real browser
does with such entries (Enter, Tab) is in tests/e2e/test_bad_input_browser.py."""

from __future__ import annotations

import ast
import pathlib
from dataclasses import dataclass, replace

import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS
from mac_core.experiments import mixing, mlmc_lab
from mac_core.learning.config import FIELD_RANGES, ConfigError, TrainConfig
from mac_core.model.grid import MAX_SIZE, PARAM_RANGES, GridError
from mac_core.serving.limits import Limits
from ui.widgets import box_problem, fmt_number, grid_caption

ROOT = pathlib.Path(__file__).resolve().parents[1]
BUILDER, TRAIN = "app_pages/grid_builder.py", "app_pages/train.py"
MLMC, MIXING = "app_pages/mlmc.py", "app_pages/mixing.py"


@dataclass(frozen=True)
class Box:
    page: str
    key: str
    label: str
    low: float
    high: float
    uses: str  # what the message says holds the kept value
    used: str = ""  # a session-state expression of the value in use ("" = the box's own key)


BOXES = [
    Box(BUILDER, "goal_reward", "Goal reward", *PARAM_RANGES["goal_reward"], "the grid keeps", "grid_spec.goal_reward"),
    Box(BUILDER, "trap_reward", "Trap reward", *PARAM_RANGES["trap_reward"], "the grid keeps", "grid_spec.trap_reward"),
    Box(BUILDER, "n_rows", "Rows", 1, MAX_SIZE, "the box keeps"),
    Box(BUILDER, "n_cols", "Columns", 1, MAX_SIZE, "the box keeps"),
    Box(TRAIN, "seeds", "Seeds", *FIELD_RANGES["seeds"], "Train uses"),
    Box(TRAIN, "budget", "Sample budget per run", *FIELD_RANGES["budget"], "Train uses"),
    Box(TRAIN, "record_points", "Record points", *FIELD_RANGES["record_points"], "Train uses"),
    Box(TRAIN, "vanilla_rollout", "Vanilla rollout N (0 = auto)", *FIELD_RANGES["vanilla_rollout"], "Train uses"),
    Box(TRAIN, "episode_length", "Episode length (0 = none)", *FIELD_RANGES["episode_length"], "Train uses"),
    Box(MLMC, "lab_seed", "Seed", 0, mlmc_lab.MAX_SEED, "the lab uses"),
    Box(MIXING, "bias_beta_a", "A: β", *mixing.BETA_RANGE, "A uses"),
    Box(MIXING, "bias_beta_b", "B: β", *mixing.BETA_RANGE, "B uses"),
]
PAGES = [BUILDER, TRAIN, MLMC, MIXING, "app_pages/lessons.py", "app_pages/theory.py", "app_pages/findings.py"]


def _open(app_path, page) -> AppTest:
    at = AppTest.from_file(app_path, default_timeout=120).run()
    at.switch_page(page).run()
    assert not at.exception, at.exception
    return at


def _used(at, box: Box):
    if not box.used:
        return at.session_state[box.key]
    name, attr = box.used.split(".")
    return getattr(at.session_state[name], attr)


def _warnings(at) -> str:
    return " ".join(w.value for w in at.warning)


def test_no_page_draws_a_number_box_of_its_own():
    """Every number box goes through ui.widgets.number_box (Streamlit's bounds act in the browser only)."""
    direct = []
    for path in sorted((ROOT / "app_pages").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr == "number_input":
                direct.append(f"{path.name}:{node.lineno}")
    assert direct == []


@pytest.mark.parametrize("page", PAGES)
def test_every_box_on_every_page_is_in_the_list(app_path, page):
    at = _open(app_path, page)
    assert {w.key for w in at.number_input} == {b.key for b in BOXES if b.page == page}


@pytest.mark.parametrize("box", BOXES, ids=lambda b: b.key)
def test_a_cleared_or_out_of_range_box_goes_back_and_says_so(app_path, box):
    at = _open(app_path, box.page)
    kept, used = at.session_state[box.key], _used(at, box)
    rng = f"{fmt_number(box.low)} to {fmt_number(box.high)}"
    whole = isinstance(kept, int)
    above = box.high + (1 if whole else 0.5)
    for bad in (None, box.low - 1, above, 10 * abs(box.high) + 10):
        at.number_input(key=box.key).set_value(bad).run()
        assert not at.exception, at.exception
        assert at.number_input(key=box.key).value == kept, bad  # the box shows the value in use
        assert _used(at, box) == used, bad
        message = _warnings(at)
        assert message.startswith(f"{box.label}: ") and rng in message, (bad, message)
        assert f"{box.uses} {fmt_number(kept)}." in message, (bad, message)
        if bad is None:
            assert "left empty" in message
    good = box.high if box.high != kept else box.low
    at.number_input(key=box.key).set_value(good).run()
    assert not at.exception and at.number_input(key=box.key).value == good
    assert not at.warning, _warnings(at)
    if box.used:
        assert _used(at, box) == good


def test_the_message_shows_once_and_the_next_good_value_is_used(app_path):
    at = _open(app_path, BUILDER)
    at.number_input(key="goal_reward").set_value(1e9).run()
    assert "Goal reward: 1,000,000,000 is outside -100 to 100; the grid keeps 1." in _warnings(at)
    at.run()
    assert not at.warning  # drawn once: the next rerun no longer repeats it
    at.number_input(key="goal_reward").set_value(-2.5).run()
    assert at.session_state["grid_spec"].goal_reward == -2.5


def test_train_uses_the_box_and_says_so_once_a_run_is_on_screen(app_path):
    at = _open(app_path, TRAIN)
    at.number_input(key="seeds").set_value(100).run()
    assert "Seeds: 100 is outside 1 to 10; Train uses 5." in _warnings(at)
    next(b for b in at.button if b.key == "train_step").click().run()
    assert len(at.session_state["trainer"].config.seeds) == 5  # the value the message named
    at.number_input(key="seeds").set_value(None).run()
    assert "Seeds: the box was left empty (it takes 1 to 10); the next run (after Reset) uses 5." in _warnings(at)
    at.number_input(key="seeds").set_value(2).run()
    assert any("Seeds 5 → 2" in i.value for i in at.info)


def test_the_train_caption_names_the_run_on_screen_and_the_pending_grid_apart(app_path):
    at = _open(app_path, TRAIN)

    def caption():
        return next(c.value for c in at.caption if c.value.startswith(("Grid:", "Run on screen:")))

    assert caption() == "Grid: **paper-10x10** 10×10 (change it on the Grid builder page)"
    next(b for b in at.button if b.key == "train_step").click().run()
    assert caption().startswith("Run on screen: **paper-10x10** 10×10")
    at.switch_page(BUILDER).run()
    at.selectbox(key="preset").set_value("maze").run()
    at.switch_page(TRAIN).run()
    assert not at.exception
    assert at.session_state["trainer"].spec == PRESETS["paper-10x10"]  # the charts are still this run's
    assert caption() == (
        "Run on screen: **paper-10x10** 10×10 · pending for the next run: **maze** "
        f"{PRESETS['maze'].shape[0]}×{PRESETS['maze'].shape[1]} (applies on Reset)"
    )
    assert any("the grid paper-10x10 → maze" in i.value for i in at.info)  # what Reset will change
    next(b for b in at.button if b.key == "train_reset").click().run()
    assert caption().startswith("Grid: **maze**")


def test_box_messages_and_captions_as_text():
    assert box_problem("Seeds", 3, 1, 10, 5, "Train uses") == ""
    assert box_problem("Seeds", 0, 1, 10, 5, "Train uses") == "Seeds: 0 is outside 1 to 10; Train uses 5."
    assert box_problem("Goal reward", None, -100.0, 100.0, 1.0, "the grid keeps") == (
        "Goal reward: the box was left empty (it takes -100 to 100); the grid keeps 1."
    )
    assert box_problem("β", 8.25, 0.0, 8.0, 0.5, "A uses") == "β: 8.25 is outside 0 to 8; A uses 0.5."
    six, ten = PRESETS["paper-6x6"], PRESETS["paper-10x10"]
    assert grid_caption(None, six).startswith("Grid: **paper-6x6** 6×6")
    assert grid_caption(six, six).startswith("Run on screen: **paper-6x6** 6×6")
    assert "pending" not in grid_caption(six, six)
    assert "· pending for the next run: **paper-10x10** 10×10" in grid_caption(six, ten)


@pytest.mark.parametrize("name", ["t_max", "vanilla_rollout", "episode_length", "budget", "record_points"])
def test_the_config_accepts_exactly_its_ranges(name):
    lo, hi = FIELD_RANGES[name]
    TrainConfig(**{name: lo})
    TrainConfig(**{name: hi})
    for bad in (lo - 1, hi + 1) if name != "t_max" else (lo // 2, hi * 2):  # T_max: powers of two
        with pytest.raises(ConfigError, match=name):
            TrainConfig(**{name: bad})


def test_seeds_and_grid_numbers_accept_exactly_their_ranges():
    lo, hi = FIELD_RANGES["seeds"]
    TrainConfig(seeds=tuple(range(hi)))
    with pytest.raises(ConfigError, match="seeds"):
        TrainConfig(seeds=tuple(range(hi + 1)))
    spec = PRESETS["paper-6x6"]
    for name, (lo, hi) in PARAM_RANGES.items():
        replace(spec, **{name: lo})
        for bad in (lo - 0.01, hi + 0.01):
            with pytest.raises(GridError, match=name):
                replace(spec, **{name: bad})


def test_a_host_cap_lowers_the_range_the_box_offers(app_path, monkeypatch):
    assert Limits(seeds=3).field_range("seeds") == (1, 3)
    assert Limits().field_range("vanilla_rollout") == FIELD_RANGES["vanilla_rollout"]
    monkeypatch.setenv("MACLAB_MAX_SEEDS", "3")
    at = _open(app_path, TRAIN)
    at.number_input(key="seeds").set_value(5).run()
    assert at.session_state["seeds"] == 3 and "Seeds: 5 is outside 1 to 3; Train uses 3." in _warnings(at)
