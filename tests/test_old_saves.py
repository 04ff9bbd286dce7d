"""Files saved by an older MAC Lab load: a config JSON, a saved training and a link written before
lr_vanilla, rollout_start, episode_length (and the learner's critic_radius, nu, sigma, adagrad_eps)
existed. The files in tests/data were written by the code of commit 1c930e6 (`git worktree add` it, then
`TrainConfig(...).to_json()`, `Trainer(cfg).to_json()` after `advance(10_000)`, and the Train page's
`ui.training.config_to_query`). Each field a file lacks takes its default, and a note says so."""

import os
import subprocess
import sys
import urllib.parse

import pytest

from mac_core.learning.config import TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.serving.links import config_from_query, config_to_query

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "tests", "data")
SAVED = TrainConfig(
    map="paper-6x6",
    method="both",
    t_max=8,
    lr_actor=0.01,
    lr_critic=0.01,
    lr_reward=0.01,
    seeds=(0, 1),
    budget=20_000,
    record_points=20,
    tau_points=2,
)
"""What the old code saved (the new fields at their defaults)."""
NEW_FIELDS = ("lr_vanilla", "rollout_start", "episode_length", "critic_radius", "nu", "sigma", "adagrad_eps")


def _read(name):
    with open(os.path.join(DATA, name), encoding="utf-8") as fh:
        return fh.read()


def _noted(notes, names):
    assert len(notes) == len(names), notes
    for name, note in zip(names, notes, strict=True):
        assert note.startswith(name) and "not in" in note and "default" in note, note
        assert repr(getattr(TrainConfig(), name)) in note or str(getattr(TrainConfig(), name)) in note


def test_an_old_config_json_loads_with_the_new_fields_at_their_defaults_and_a_note_each():
    notes = []
    assert TrainConfig.from_json(_read("config-1c930e6.json"), notes) == SAVED
    _noted(notes, NEW_FIELDS)
    fresh = []
    TrainConfig.from_json(SAVED.to_json(), fresh)
    assert fresh == []  # today's files get no note


def test_an_old_saved_training_names_its_format_and_gives_its_config():
    text = _read("trainer-1c930e6.json")
    with pytest.raises(ValueError, match=r"older MAC Lab \(mac-lab-trainer/1.*train --config FILE"):
        Trainer.from_json(text)
    notes = []
    assert Trainer.saved_config(text, notes) == SAVED
    _noted(notes, NEW_FIELDS)


def test_an_old_link_loads_with_the_fields_it_predates_at_their_defaults_and_a_note_each():
    query = dict(urllib.parse.parse_qsl(_read("link-1c930e6.txt").strip().lstrip("?")))
    notes = []
    cfg, spec, problems = config_from_query(query, notes=notes)
    assert problems == [] and spec.name == "paper-6x6"
    assert cfg.replace(map="paper-6x6") == SAVED.replace(tau_points=cfg.tau_points)  # no tau_points in a link
    _noted(notes, ("lr_vanilla", "rollout_start", "episode_length"))
    fresh = []
    config_from_query(config_to_query(cfg, spec), notes=fresh)
    assert fresh == []


def test_train_starts_again_from_an_old_file_and_says_what_it_filled_in(tmp_path):
    cmd = [sys.executable, "-m", "mac_core", "train", "--config", os.path.join(DATA, "trainer-1c930e6.json")]
    done = subprocess.run([*cmd, "--budget", "1000", "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if line.startswith("note: --config")]
    assert [n.split(": ")[2] for n in notes] == list(NEW_FIELDS)
    written = (tmp_path / "train.config.json").read_text()
    again = []
    assert TrainConfig.from_json(written, again) == SAVED.replace(budget=1000) and again == []


def test_the_train_page_says_what_an_old_link_could_not_carry(app_path):
    from streamlit.testing.v1 import AppTest

    query = dict(urllib.parse.parse_qsl(_read("link-1c930e6.txt").strip().lstrip("?")))
    at = AppTest.from_file(app_path, default_timeout=60)
    for key, value in query.items():
        at.query_params[key] = value
    at.run()
    at.switch_page("app_pages/train.py").run()
    assert not at.exception
    assert not at.warning  # nothing in the link was wrong
    notice = " ".join(i.value for i in at.info)
    for name in ("lr_vanilla", "rollout_start", "episode_length"):
        assert name in notice and "written before the setting existed" in notice, notice
    assert at.session_state["t_max"] == 8  # what the link did carry is used
    fresh = AppTest.from_file(app_path, default_timeout=60)
    fresh.query_params["projector"] = "1"  # a link that carries no experiment: nothing to say
    fresh.run()
    fresh.switch_page("app_pages/train.py").run()
    assert "written before" not in " ".join(i.value for i in fresh.info)
