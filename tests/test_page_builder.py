"""Grid builder under AppTest, plus the click handling as pure functions (AppTest cannot click plotly)."""

import json

import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS, GridError, GridSpec
from ui.widgets import CanvasClicks, paint_cells, selected_cells


@pytest.fixture
def at(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    at.switch_page("app_pages/grid_builder.py").run()
    assert not at.exception
    return at


def _grid(at) -> GridSpec:
    return at.session_state["grid_spec"]


def _metric(at, label):
    return next(m.value for m in at.metric if m.label.startswith(label))


def test_renders_with_facts(at):
    assert at.title[0].value == "Grid builder"
    assert _metric(at, "States") == "100"
    assert _metric(at, "τ_mix") == "64 steps"
    assert at.radio(key="brush").value == "wall"
    assert at.text_area(key="map_text").value == PRESETS["paper-10x10"].to_text()


def test_preset_changes_the_grid(at):
    at.selectbox(key="preset").set_value("maze").run()
    assert not at.exception
    assert _grid(at) == PRESETS["maze"]
    assert at.text_area(key="map_text").value == PRESETS["maze"].to_text()
    assert _metric(at, "Shortest path") == f"{PRESETS['maze'].shortest_path()} steps"


def test_text_edit_changes_the_grid(at):
    at.text_area(key="map_text").set_value("S..\n.#.\n..G").run()
    assert not at.exception and not at.error
    assert _grid(at).rows == ("S..", ".#.", "..G")
    assert _metric(at, "States") == "8"
    assert at.selectbox(key="preset").value == "(custom)"


def test_invalid_text_shows_the_error_and_keeps_the_last_valid_grid(at):
    before = _grid(at)
    at.text_area(key="map_text").set_value("S.#\n##G").run()
    assert not at.exception
    assert any("cannot be reached" in e.value for e in at.error)
    assert _grid(at) == before
    at.text_area(key="map_text").set_value("S.X\n..G").run()
    assert any("unknown character 'X'" in e.value for e in at.error)
    at.text_area(key="map_text").set_value("S..\n..G").run()
    assert not at.error and _grid(at).rows == ("S..", "..G")


def test_parameters_change_the_grid(at):
    at.slider(key="slip").set_value(0.2).run()
    assert _grid(at).slip == pytest.approx(0.2)
    at.number_input(key="goal_reward").set_value(2.0).run()
    assert _grid(at).goal_reward == 2.0 and _grid(at).slip == pytest.approx(0.2)
    assert "Probability" in at.slider(key="slip").help  # help text from the GridSpec docstring


def test_new_empty_grid(at):
    at.number_input(key="n_rows").set_value(4).run()
    at.number_input(key="n_cols").set_value(7).run()
    at.button[0].click().run()
    assert _grid(at).shape == (4, 7)
    assert _metric(at, "Shortest path") == "9 steps"


def test_a_60x60_grid_shows_its_facts_and_says_why_the_mixing_time_is_left_out(at):
    at.number_input(key="n_rows").set_value(60).run()
    at.number_input(key="n_cols").set_value(60).run()
    at.button[0].click().run()
    assert not at.exception and not at.error
    assert _grid(at).shape == (60, 60)
    assert _metric(at, "States") == "3600"
    assert _metric(at, "Shortest path") == "118 steps"
    assert _metric(at, "τ_mix") == "skipped"
    assert _metric(at, "J* (optimal)") == f"{1 / 118:.4g}"  # one goal reward every 118 moves (landing on G resets)
    assert any("left out here" in c.value for c in at.caption)


def test_upload_text_json_and_bad_files(at):
    up = at.file_uploader(key="upload")
    up.set_value(("m.txt", b"S.\n.G\n", "text/plain")).run()
    assert _grid(at).rows == ("S.", ".G") and _grid(at).name == "m"
    spec = GridSpec.from_text("S..G", slip=0.1, name="line")
    at.file_uploader(key="upload").set_value(("g.json", spec.to_json().encode(), "application/json")).run()
    assert _grid(at) == spec
    at.file_uploader(key="upload").set_value(("bad.json", b"{not json", "application/json")).run()
    assert any("not valid JSON" in e.value for e in at.error)
    assert _grid(at) == spec
    at.file_uploader(key="upload").set_value(("bin.txt", b"\xff\xfe\x00", "text/plain")).run()
    assert any("not UTF-8" in e.value for e in at.error)


def test_downloads_carry_the_map(at):
    assert len(at.get("download_button")) == 2


def test_grid_carries_over_to_other_pages(at):
    at.selectbox(key="preset").set_value("two-rooms").run()
    at.switch_page("app_pages/mixing.py").run()
    assert not at.exception
    at.switch_page("app_pages/grid_builder.py").run()
    assert _grid(at) == PRESETS["two-rooms"]
    assert at.text_area(key="map_text").value == PRESETS["two-rooms"].to_text()


# -- click handling ---------------------------------------------------------------------------------------
def _sel(*cells):
    return {"selection": {"points": [{"customdata": [r, c], "x": c, "y": r} for r, c in cells], "box": [], "lasso": []}}


def test_selected_cells_reads_customdata():
    assert selected_cells(_sel((1, 2), (0, 0))) == [(1, 2), (0, 0)]
    assert selected_cells(None) == [] and selected_cells({"selection": {"points": [{"x": 1}]}}) == []
    # what the browser really sends for a numpy customdata (a typed array becomes an object)
    real = {"selection": {"points": [{"curve_number": 7, "x": 4, "y": 3, "customdata": {"0": 3, "1": 4}}]}}
    assert selected_cells(real) == [(3, 4)]
    assert selected_cells({"selection": {"points": [{"x": 2, "y": 5}]}}) == [(5, 2)]


def test_paint_moves_the_start_and_validates():
    spec = GridSpec.from_text("S..\n...\n..G")
    moved = paint_cells(spec, [(1, 1)], "S")
    assert moved.rows == ("...", ".S.", "..G")
    assert paint_cells(spec, [(0, 1), (1, 1)], "#").rows == ("S#.", ".#.", "..G")
    with pytest.raises(GridError, match="no start"):
        paint_cells(spec, [(0, 0)], "#")
    with pytest.raises(GridError, match="cannot be reached"):
        paint_cells(spec, [(1, 2), (2, 1)], "#")


def test_a_selection_is_applied_once():
    store = {}
    clicks = CanvasClicks(store)
    spec = GridSpec.from_text("S..\n...\n..G")
    new = clicks.apply(spec, _sel((0, 1)), "#")
    assert new.rows[0] == "S#."
    # the grid changed, so the chart is redrawn with an empty selection
    assert clicks.apply(new, None, "~") is None
    # a rerun from another widget with the selection still there (same grid): not applied again
    same = paint_cells(spec, [(0, 2)], ".")  # painting free on free: grid unchanged
    clicks.apply(same, _sel((0, 2)), ".")
    assert clicks.apply(same, _sel((0, 2)), "#") is None
    # deselecting and clicking the same cell again paints it
    assert clicks.apply(same, _sel(), "#") is None
    assert clicks.apply(same, _sel((0, 2)), "#").rows[0] == "S.#"
    json.dumps(store)  # the store holds plain data
