from streamlit.testing.v1 import AppTest


def _open(app_path):
    at = AppTest.from_file(app_path, default_timeout=120)
    at.run()
    at.session_state["grid_spec"] = __import__("mac_core").PRESETS["paper-6x6"]
    at.switch_page("app_pages/mlmc.py").run()
    assert not at.exception, at.exception
    return at


def test_runs_the_comparison_and_survives_a_larger_t_max(app_path):
    at = _open(app_path)
    at.select_slider(key="lab_tmax").set_value(8)
    at.select_slider(key="lab_n").set_value(250).run()
    next(b for b in at.button if b.key == "lab_run_button").click().run()
    assert not at.exception, at.exception
    assert len(at.dataframe) == 1
    at.select_slider(key="lab_tmax").set_value(32).run()
    assert not at.exception, at.exception
    assert any("last comparison" in c.value for c in at.caption)


def test_sharpened_and_start_cell_options(app_path):
    at = _open(app_path)
    at.radio(key="lab_policy").set_value("sharpened")
    at.radio(key="lab_start").set_value("start")
    at.select_slider(key="lab_tmax").set_value(4)
    at.select_slider(key="lab_n").set_value(250).run()
    next(b for b in at.button if b.key == "lab_run_button").click().run()
    assert not at.exception, at.exception
    assert any("sharpened policy" in s.value for s in at.subheader)
