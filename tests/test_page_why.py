"""The Train page's why: the sentence under the verdict is `why.why` of the run on screen, and a grid with
nothing to learn (or a goal next to S) is said so before any training."""

import time

from streamlit.testing.v1 import AppTest

from mac_core import PRESETS, GridSpec
from mac_core.experiments import verdict
from mac_core.presentation import why


def _train_page(app_path, spec=None, query=None):
    at = AppTest.from_file(app_path, default_timeout=60)
    if query:
        at.query_params.update(query)
    at.run()
    if spec is not None:
        at.session_state["grid_spec"] = spec
    at.switch_page("app_pages/train.py").run()
    assert not at.exception, at.exception
    return at


def test_the_why_under_the_verdict_is_the_run_s(app_path):
    at = _train_page(app_path, query={"map": "paper-6x6", "t_max": "8", "budget": "4000", "seeds": "3"})
    next(b for b in at.button if b.key == "train_start").click().run()
    tr = at.session_state["trainer"]
    deadline = time.monotonic() + 60
    while not tr.done and time.monotonic() < deadline:
        time.sleep(0.05)
    at.session_state["worker"].stop()
    at.run()
    assert not at.exception, at.exception
    v = verdict.verdict(tr.table(), tr.j_star)
    sentence = why.why(tr.config, tr.mdp, v, tr.table(), tr.j_star)
    shown = [m for m in at.markdown if m.value.startswith("**Why.**")]
    assert [m.value for m in shown] == [f"**Why.** {sentence}"]
    assert shown[0].help
    assert "Each rollout starts where the last one ended" in sentence


def _notes(at) -> list[str]:
    return [i.value for i in at.info if "Nothing to learn" in i.value or "one step from S" in i.value]


def test_a_slip_1_grid_says_there_is_nothing_to_learn_before_training(app_path):
    at = _train_page(app_path, GridSpec(rows=PRESETS["paper-6x6"].rows, slip=1.0))
    assert at.session_state["trainer"] is None if "trainer" in at.session_state else True
    (note,) = _notes(at)
    assert note.startswith("Nothing to learn on this grid") and "slip 1" in note


def test_a_goal_next_to_s_is_called_trivially_easy(app_path):
    (note,) = _notes(_train_page(app_path, GridSpec.from_text("SG..\n....")))
    assert note.startswith("The goal is one step from S") and "trivially easy" in note


def test_an_ordinary_grid_has_no_such_note(app_path):
    assert _notes(_train_page(app_path, PRESETS["paper-6x6"])) == []
