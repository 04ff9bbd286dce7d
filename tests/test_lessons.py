"""The lessons: every claim of every step holds on the data of the experiment its click sets up, and the
click sets up exactly that experiment on the page."""

import pytest
from streamlit.testing.v1 import AppTest

from mac_core.presentation import lessons as L
from ui.lessons import PAGE_FILES, PAGE_NAMES

STEPS = L.all_steps()
IDS = [f"lesson{i + 1}-step{k + 1}" for i, k, _ in STEPS]


@pytest.mark.parametrize("step", [s for _, _, s in STEPS], ids=IDS)
def test_every_claim_of_the_step_holds_on_its_data(step):
    findings = step.findings()
    assert findings, "a step without a checked claim"
    failed = [f"{f.claim} (seen: {f.seen})" for f in findings if not f.holds]
    assert not failed, failed


def test_lessons_are_complete():
    assert [lesson.title[:2] for lesson in L.LESSONS] == ["1.", "2.", "3."]
    for lesson in L.LESSONS:
        assert len(lesson.steps) >= 3 and lesson.title and lesson.goal
        for step in lesson.steps:
            assert step.page in L.PAGES and step.page in PAGE_FILES and step.page in PAGE_NAMES
            assert step.setup and step.watch and step.check is not None


def test_a_planted_false_claim_is_caught():
    """The checks read the data: the same step with a different grid no longer holds."""
    from dataclasses import replace

    from mac_core import PRESETS

    step = L.MIXING.steps[0]
    assert all(f.holds for f in step.findings())
    assert not all(f.holds for f in replace(step, grid=PRESETS["paper-6x6"]).findings())


def _unchecked_quotes(step, findings) -> list[str]:
    """What the step's text quotes that no finding tests: a finding's quoted number missing from the text, or a
    calibrated number (m ± s) of the text that no finding quotes."""
    quoted = [f.quoted for f in findings if f.quoted]
    missing = [q for q in quoted if q not in step.watch]
    rest = step.watch
    for q in sorted(quoted, key=len, reverse=True):
        rest = rest.replace(q, "")
    return missing + [rest[max(0, i - 12) : i + 12] for i in range(len(rest)) if rest[i] == "±"]


@pytest.mark.parametrize(
    "k", range(len(L.CLAIM.steps)), ids=[f"lesson3-step{k + 1}" for k in range(len(L.CLAIM.steps))]
)
def test_every_number_quoted_in_the_text_is_the_one_its_check_tests(k):
    step = L.CLAIM.steps[k]
    assert not _unchecked_quotes(step, step.findings())


def test_a_text_quoting_another_number_than_its_check_is_caught():
    from dataclasses import replace

    step = L.CLAIM.steps[2]
    findings = step.findings()
    quote = L._mac_band("restart-10").quote()
    assert quote in step.watch and not _unchecked_quotes(step, findings)
    m, s = quote.split(" ± ")
    planted = replace(step, watch=step.watch.replace(quote, f"{float(m) + 0.01:.2f} ± {s}"))
    assert _unchecked_quotes(planted, findings)


def test_the_calibration_is_each_experiment_of_lesson_3_on_ten_other_seeds():
    assert [s.train for s in L.CLAIM.steps] == [c for _, c in L.CLAIM_CONFIGS]
    for name, config in L.CLAIM_CONFIGS:
        cal = L.calibration(name)
        assert len(cal.config.seeds) == 10 and not set(cal.config.seeds) & set(config.seeds), name
        assert cal.config == config.replace(seeds=cal.config.seeds), name
        for method in config.methods:
            assert len(cal.final[method]) == len(cal.updates[method]) == 10, name


def _planted_csv(tmp_path, monkeypatch, change) -> None:
    """Point the lessons at a copy of the calibration whose rows `change(row)` edited."""
    import csv

    with open(L.CALIBRATION_CSV, encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    path = tmp_path / "lesson_calibration.csv"
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(change(dict(r)) for r in rows)
    monkeypatch.setattr(L, "CALIBRATION_CSV", path)


def test_a_calibrated_mean_three_standard_errors_off_is_caught(tmp_path, monkeypatch):
    """MAC's calibrated mean on the 10×10 grid from S, moved up by 3 standard errors of the calibration's mean:
    the lesson's seeds no longer agree with it, and every other claim of the step still holds."""
    import math

    step = L.CLAIM.steps[2]
    band = L._mac_band("restart-10")
    claim = next(f.claim for f in step.findings() if f.quoted == band.quote())
    shift = 3 * band.sd / math.sqrt(band.n)

    def up(row):
        if row["step"] == "restart-10":
            row["mac"] = repr(float(row["mac"]) + shift)
        return row

    _planted_csv(tmp_path, monkeypatch, up)
    assert L._mac_band("restart-10").mean == pytest.approx(band.mean + shift)
    failed = [f.claim.split(":")[0] for f in step.findings() if not f.holds]
    assert failed == [claim.split(":")[0]]


def test_a_calibration_of_another_experiment_is_caught(tmp_path, monkeypatch):
    import json

    def other_budget(row):
        if row["step"] == "episodes-6":
            row["config"] = json.dumps({**json.loads(row["config"]), "budget": 500_000})
        return row

    _planted_csv(tmp_path, monkeypatch, other_budget)
    failed = [f.claim for f in L.CLAIM.steps[5].findings() if not f.holds]
    assert len(failed) == 1 and failed[0].startswith("the calibration ran this experiment")


def _open_step(app_path, i, k):
    at = AppTest.from_file(app_path, default_timeout=120).run()
    at.switch_page("app_pages/lessons.py").run()
    if i:
        at.selectbox(key="lesson_select").set_value(i).run()
    for _ in range(k):
        at.button(key="lesson_next").click().run()
    assert at.subheader[0].value.startswith(f"Step {k + 1} of ")
    at.button(key="lesson_run").click().run()
    assert not at.exception
    return at


def _metric(at, label):
    return next(m.value for m in at.metric if m.label.startswith(label))


@pytest.mark.parametrize("i, k", [(i, k) for i, k, _ in STEPS], ids=IDS)
def test_the_click_sets_up_the_checked_experiment(app_path, i, k):
    step = L.LESSONS[i].steps[k]
    at = _open_step(app_path, i, k)
    assert at.title[0].value == L.PAGES[step.page]
    assert at.session_state["grid_spec"] == step.grid
    for key, value in step.state.items():
        assert at.session_state[key] == value, key
    guide = "\n".join(m.value for m in at.sidebar.markdown)
    assert step.watch in guide  # what to watch, beside the page
    if step.page == "builder":
        assert _metric(at, "τ_mix (uniform)") == f"{L._tau_uniform(step.grid)} steps"
    if step.page == "mixing":
        assert _metric(at, "τ_mix(π_β)") == str(L._beta_facts(step.grid, step.state["beta"]).tau)
    if step.page == "train":  # the page's own run (one Step of it) has exactly the config the check trained
        at.button(key="train_step").click().run()
        assert not at.exception
        config = at.session_state["trainer"].config
        assert config.grid_spec() == step.grid and config.replace(map=step.train.map) == step.train


@pytest.mark.parametrize("k", [0, 1], ids=["stationary", "from-S"])
def test_the_mlmc_lab_computes_what_the_check_read(app_path, k):
    at = _open_step(app_path, 1, k)
    at.button(key="lab_run_button").click().run()
    assert not at.exception
    _, _, sweep, means = at.session_state["lab_result"]
    assert (sweep, means) == L.lab_run(L.MLMC.steps[k])


def test_next_in_the_sidebar_moves_on(app_path):
    at = _open_step(app_path, 0, 0)
    at.button(key="lesson_bar_next").click().run()
    assert at.title[0].value == "Lessons"
    assert at.subheader[0].value == f"Step 2 of 5: {L.MIXING.steps[1].title}"
    at.button(key="lesson_prev").click().run()
    assert at.subheader[0].value.startswith("Step 1 of 5")
    assert at.button(key="lesson_prev").disabled


def test_projector_mode_survives_the_one_click(app_path):
    """st.switch_page starts the next page without widget states: the projector toggle must not switch off."""
    at = AppTest.from_file(app_path, default_timeout=120)
    at.query_params["projector"] = "1"
    at.run()
    at.switch_page("app_pages/lessons.py").run()
    at.button(key="lesson_run").click().run()
    assert at.title[0].value == "Grid builder"
    assert at.toggle(key="projector").value is True


def test_the_last_step_offers_the_next_lesson(app_path):
    at = _open_step(app_path, 0, 4)
    at.switch_page("app_pages/lessons.py").run()
    assert at.button(key="lesson_next").disabled
    at.button(key="lesson_next_lesson").click().run()
    assert at.selectbox(key="lesson_select").value == 1
    assert at.subheader[0].value.startswith("Step 1 of 5: " + L.MLMC.steps[0].title)
