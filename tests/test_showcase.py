"""Home's two experiments: MAC wins when every rollout starts at S, the two tie in the paper's formulation.

Each is trained headless on its own seeds at its own budget, as the Home button starts it; its verdict and
the numbers Home quotes come from the data. The Home buttons are clicked under AppTest: Train & compare opens
with the experiment's config and is training it.
"""

import time

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

from mac_core.experiments import verdict
from mac_core.learning.trainer import Trainer
from mac_core.presentation import lessons, showcase, why


@pytest.fixture(scope="module")
def trained():
    out = {}
    for show in showcase.SHOWCASES:
        tr = Trainer(show.config)
        tr.advance(show.config.budget)
        out[show.key] = tr
    return out


def _verdict(tr):
    return verdict.verdict(tr.table(), tr.j_star, {(r.method, r.seed) for r in tr.runs if r.stop_reason})


@pytest.mark.parametrize("show", showcase.SHOWCASES, ids=lambda s: s.key)
def test_each_experiment_reaches_its_verdict_on_its_seeds(trained, show):
    v = _verdict(trained[show.key])
    assert v.samples == show.config.budget
    assert v.outcome == show.expected, (v.sentence, v.estimates)


def test_the_win_is_large_and_the_tie_is_close(trained):
    win, tie = _verdict(trained["win"]), _verdict(trained["tie"])
    assert win.estimates["mac"].low > 0.9 and win.estimates["vanilla"].high < 0.05
    assert abs(tie.estimates["mac"].mean - tie.estimates["vanilla"].mean) < 0.02
    assert min(e.mean for e in tie.estimates.values()) > 0.95


def test_in_the_win_vanilla_never_sees_a_reward(trained):
    """Home: vanilla's rollouts never reach the goal, so it never sees a reward: its J stays at the uniform
    policy's on every record of every seed, while MAC's moves."""
    t = trained["win"].table()
    van, mac = t["J"][t["method"] == "vanilla"], t["J"][t["method"] == "mac"]
    assert np.all(van == t["J"][0]) and mac.max() > 10 * t["J"][0]


def test_the_win_shows_before_the_budget_is_spent():
    """MAC is ahead by 80% of the budget, so the run reads "MAC ahead" a while before it ends."""
    tr = Trainer(showcase.WIN.config)
    tr.advance(int(0.8 * showcase.WIN.config.budget))
    assert _verdict(tr).outcome == "mac"


def test_the_experiments_are_lesson_3s_and_home_quotes_its_calibration():
    assert showcase.WIN.config == dict(lessons.CLAIM_CONFIGS)["restart-6"]
    assert showcase.TIE.config == dict(lessons.CLAIM_CONFIGS)["continue-6"]
    assert showcase.WIN.config.rollout_start == "restart" and showcase.TIE.config.rollout_start == "continue"
    assert showcase.WIN.config.replace(rollout_start="continue") == showcase.TIE.config  # Home: "the same but for"
    for show in showcase.SHOWCASES:
        cal = lessons.calibration(show.calibration)
        for m in ("mac", "vanilla"):
            assert f"{float(np.mean(cal.final[m])):.2g} J*" in show.text()
    d = showcase.WIN.config.grid_spec().shortest_path()
    n = showcase.WIN.config.learner("vanilla").rollout
    assert (d, n) == (10, 4) and f"{d} steps from S" in showcase.WIN.text() and f"{n}-sample" in showcase.WIN.text()


def test_the_why_of_each_experiment_names_its_reason(trained):
    for key, needle in (("win", "never sees a reward"), ("tie", "both see the rewards")):
        tr = trained[key]
        sentence = why.why(tr.config, tr.mdp, _verdict(tr), tr.table(), tr.j_star)
        assert needle in sentence, sentence


@pytest.mark.parametrize("show", showcase.SHOWCASES, ids=lambda s: s.key)
def test_a_home_button_opens_train_and_starts_that_experiment(app_path, show):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    assert not at.exception
    next(b for b in at.button if b.key == f"home_{show.key}").click().run()
    assert not at.exception, at.exception
    tr = at.session_state["trainer"]
    try:
        assert tr is not None and tr.config.grid_spec() == show.config.grid_spec()
        assert tr.config.replace(map=show.config.map) == show.config
        deadline = time.monotonic() + 60
        while tr.samples() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert tr.samples() > 0, "the training did not start by itself"
        assert at.session_state["rollout_start"] == show.config.rollout_start
    finally:
        w = at.session_state["worker"]
        if w is not None:
            w.stop()


def test_home_links_the_findings_page(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.run()
    assert "findings" in {p.proto.page for p in at.get("page_link")}
