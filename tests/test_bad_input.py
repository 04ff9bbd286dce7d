"""Bad input everywhere: every entry of BAD_INPUTS is driven through the app under AppTest.

Each asserts that the page shows a message naming the setting and its rule, shows no exception, keeps
the last good state (the grid in use, the Train page's URL) and leaves a running training untouched (the
same Trainer, config and worker, still advancing). Builder and Train-page entries share one session in
which a training runs at 5 iterations/s the whole time; link entries each open a fresh session (a link is
read on the first visit). What AppTest cannot reach (clicks on the grid chart, numbers typed into a box
and applied with Enter or Tab) is in tests/e2e/test_bad_input_browser.py; every number box of every page
is in tests/test_number_boxes.py.
"""

from __future__ import annotations

import json
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from streamlit.testing.v1 import AppTest

from mac_core import PRESETS
from mac_core.model.grid import MAX_JSON_DEPTH, MAX_SIZE

BUILDER, TRAIN = "app_pages/grid_builder.py", "app_pages/train.py"


@dataclass(frozen=True)
class Bad:
    id: str
    page: str  # BUILDER, TRAIN, or "link" (a fresh session opening the Train page with `query`)
    says: tuple[str, ...]  # the message names the setting and the rule: all of these appear in one message
    act: Callable | None = None  # what the user does (on `page`), given the AppTest
    query: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)  # the host's caps (MACLAB_*): a fresh session reads them


def text(t):
    return lambda at: at.text_area(key="map_text").set_value(t).run()


def upload(name, data):
    return lambda at: at.file_uploader(key="upload").set_value((name, data, "application/octet-stream")).run()


def widget(key, value):
    def act(at):
        w = next(
            w for kind in (at.selectbox, at.select_slider, at.number_input, at.radio) for w in kind if w.key == key
        )
        w.set_value(value).run()

    return act


def clicks(*acts):
    def act(at):
        for a in acts:
            a(at)

    return act


def preset(name):
    return widget("preset", name)


WIDE = "S" + "." * MAX_SIZE + "\n" + "." * MAX_SIZE + "G"
TWELVE = "\n".join(["S" + "." * 11] + ["." * 12] * 10 + ["." * 11 + "G"])
GRID_JSON = {"rows": ["S..", "..G"], "slip": 0.1}
BAD_INPUTS = [
    # -- map text (builder) ------------------------------------------------------------------------
    Bad("text-unknown-char", BUILDER, ("Map as text", "unknown character 'X'", "row 0, column 2"), text("S.X\n..G")),
    Bad("text-emoji", BUILDER, ("Map as text", "unknown character", "allowed"), text("S😀.\n..G")),
    Bad("text-spaces-inside", BUILDER, ("Map as text", "unknown character ' '"), text("S . G")),
    Bad("text-ragged", BUILDER, ("Map as text", "ragged rows", "same length"), text("S..\n.G")),
    Bad("text-no-start", BUILDER, ("Map as text", "no start", "one 'S'"), text("...\n..G")),
    Bad("text-two-starts", BUILDER, ("Map as text", "several starts", "exactly one 'S'"), text("S.S\n..G")),
    Bad("text-no-goal", BUILDER, ("Map as text", "no goal", "at least one 'G'"), text("S..\n...")),
    Bad("text-walled-in", BUILDER, ("Map as text", "cannot be reached", "walls or traps"), text("S#.\n##G")),
    Bad("text-only-traps", BUILDER, ("Map as text", "cannot be reached"), text("SH\nHG")),
    Bad("text-empty", BUILDER, ("Map as text", "the map is empty"), text("  \n \n")),
    Bad("text-too-wide", BUILDER, ("Map as text", f"largest allowed is {MAX_SIZE}×{MAX_SIZE}"), text(WIDE)),
    # -- uploads (builder) ---------------------------------------------------------------------------
    Bad(
        "upload-deep-json",
        BUILDER,
        ("Upload", "nested 100000 levels deep", f"at most {MAX_JSON_DEPTH}"),
        upload("deep.json", b"[" * 100_000),
    ),
    Bad(
        "upload-deep-valid-json",
        BUILDER,
        ("Upload", "nested 30 levels"),
        upload("d.json", ('{"rows":' * 30 + "1" + "}" * 30).encode()),
    ),
    Bad("upload-not-json", BUILDER, ("Upload", "not valid JSON"), upload("bad.json", b"{not json")),
    Bad("upload-binary", BUILDER, ("Upload", "not UTF-8"), upload("bin.txt", b"\xff\xfe\x00\x01")),
    Bad("upload-pickle", BUILDER, ("Upload", "not UTF-8"), upload("grid.txt", b"\x80\x04\x95\x15\x00\x00\x00")),
    Bad("upload-empty", BUILDER, ("Upload", "the file is empty"), upload("empty.txt", b"")),
    Bad("upload-too-big", BUILDER, ("Upload", "limited to 200 kB"), upload("big.txt", b"S" + b"." * 300_000)),
    Bad("upload-json-list", BUILDER, ("Upload", "'rows' list"), upload("l.json", b"[1, 2, 3]")),
    Bad(
        "upload-unknown-field",
        BUILDER,
        ("Upload", "unknown grid field(s): evil"),
        upload("g.json", json.dumps({**GRID_JSON, "evil": "__import__('os')"}).encode()),
    ),
    Bad(
        "upload-slip-text",
        BUILDER,
        ("Upload", "slip must be a number"),
        upload("g.json", json.dumps({**GRID_JSON, "slip": "abc"}).encode()),
    ),
    Bad(
        "upload-slip-nan",
        BUILDER,
        ("Upload", "slip must be in [0.0, 1.0]", "nan"),
        upload("g.json", b'{"rows": ["S..", "..G"], "slip": NaN}'),
    ),
    Bad(
        "upload-reward-huge",
        BUILDER,
        ("Upload", "goal_reward must be in [-100.0, 100.0]"),
        upload("g.json", b'{"rows": ["S..", "..G"], "goal_reward": 1e400}'),
    ),
    Bad(
        "upload-rows-numbers",
        BUILDER,
        ("Upload", "'rows' must be a list of strings"),
        upload("g.json", b'{"rows": [1, 2]}'),
    ),
    Bad(
        "upload-train-config",
        BUILDER,
        ("Upload", "training config", "not a grid"),
        upload("mac_lab_config.json", b'{"map": "paper-6x6", "t_max": 8}'),
    ),
    Bad("upload-bad-map-text", BUILDER, ("Upload", "no goal"), upload("m.txt", b"S..\n...\n")),
    # -- numbers and sequences of clicks (builder; the sizes a browser cannot type are in the e2e test) -------
    Bad(
        "bad-text-then-brush",
        BUILDER,
        ("Map as text", "several starts"),
        clicks(text("SS\n.G"), widget("brush", "goal")),
    ),
    Bad(
        "goal-reward-cleared",
        BUILDER,
        ("Goal reward", "left empty", "-100 to 100", "keeps"),
        widget("goal_reward", None),
    ),
    Bad(
        "goal-reward-huge", BUILDER, ("Goal reward", "1,000,000,000 is outside -100 to 100"), widget("goal_reward", 1e9)
    ),
    # -- the Train page while a training runs --------------------------------------------------------------
    Bad(
        "adagrad-with-theory",
        TRAIN,
        ("Optimiser", "'adagrad' with the 'theory' schedule"),
        clicks(widget("optimizer", "adagrad"), widget("schedule", "theory")),
    ),
    Bad(
        "seeds-mid-run",
        TRAIN,
        ("Seeds: 100 is outside 1 to 10", "the next run (after Reset) uses"),
        widget("seeds", 100),
    ),
    Bad("budget-cleared-mid-run", TRAIN, ("Sample budget per run", "left empty", "1,000 to"), widget("budget", None)),
    Bad("t_max-mid-run", TRAIN, ("apply on **Reset**", "T_max 8 → 32"), widget("t_max", 32)),
    # -- links: every key read or reported -------------------------------------------------------------
    Bad("link-t_max-text", "link", ("t_max", "'abc' is not a whole number", "default 16"), query={"t_max": "abc"}),
    Bad("link-t_max-not-power", "link", ("t_max", "power of two"), query={"t_max": "7"}),
    Bad(
        "link-budget-huge",
        "link",
        ("budget", "between 1,000 and 1,000,000,000", "1,000,000,000,000"),
        query={"budget": "1e12"},
    ),
    Bad("link-budget-text", "link", ("budget", "'lots' is not a whole number"), query={"budget": "lots"}),
    Bad("link-budget-fraction", "link", ("budget", "'1500.5' is not a whole number"), query={"budget": "1500.5"}),
    Bad("link-lr-negative", "link", ("lr_actor", "(0, 1000]"), query={"lr_actor": "-1"}),
    Bad("link-lr-nan", "link", ("lr_critic", "not a finite number"), query={"lr_critic": "nan"}),
    Bad("link-method", "link", ("method", "must be one of"), query={"method": "both2"}),
    Bad(
        "link-rollout-start",
        "link",
        ("rollout_start (Rollouts start)", "'continue', 'restart'"),
        query={"rollout_start": "sometimes"},
    ),
    Bad(
        "link-episode-negative",
        "link",
        ("episode_length (Episode length)", "between 0 and 1,000,000"),
        query={"episode_length": "-5"},
    ),
    Bad(
        "link-episode-text", "link", ("episode_length", "'abc' is not a whole number"), query={"episode_length": "abc"}
    ),
    Bad("link-lr-vanilla", "link", ("lr_vanilla", "0 (MAC's step sizes) or in (0, 1000]"), query={"lr_vanilla": "-1"}),
    Bad("link-seeds-zero", "link", ("seeds", "give 1 to 10 seeds"), query={"seeds": "0"}),
    Bad("link-seeds-fraction", "link", ("seeds", "not a whole number"), query={"seeds": "2.5"}),
    Bad("link-record-points", "link", ("record_points", "between 20 and 5,000"), query={"record_points": "5"}),
    Bad("link-slip-alone", "link", ("slip", "[0.0, 1.0]", "1.5"), query={"slip": "1.5"}),
    Bad("link-stick-with-map", "link", ("stick", "[0.0, 1.0)"), query={"map": "S~G", "stick": "1"}),
    Bad("link-map-walled", "link", ("map", "cannot be reached"), query={"map": "S#G"}),
    Bad("link-map-unknown-preset", "link", ("map", "unknown preset 'paper-12x12'"), query={"map": "paper-12x12"}),
    Bad(
        "link-map-too-wide",
        "link",
        ("map", f"largest allowed is {MAX_SIZE}×{MAX_SIZE}"),
        query={"map": WIDE.replace("\n", "/")},
    ),
    Bad("link-unknown-key", "link", ("ignored 'colour'", "not a setting of this version"), query={"colour": "red"}),
    Bad(
        "link-stale",
        "link",
        ("tau_points", "not set by a link", "ignored 'lr'", "older version"),
        query={"tau_points": "3", "lr": "0.1", "t_max": "8"},
    ),
    Bad(
        "link-together-invalid",
        "link",
        ("optimizer (Optimiser)", "'theory' schedule", "defaults are used"),
        query={"optimizer": "adagrad", "schedule": "theory"},
    ),
    # -- the host's caps -----------------------------------------------------------------------------------
    Bad(
        "link-over-host-budget",
        "link",
        ("budget", "at most 1,000,000 samples per run", "MACLAB_MAX_BUDGET"),
        query={"budget": "5000000"},
        env={"MACLAB_MAX_BUDGET": "1e6"},
    ),
    Bad(
        "link-over-host-seeds",
        "link",
        ("seeds", "at most 2 seeds", "MACLAB_MAX_SEEDS"),
        query={"seeds": "3"},
        env={"MACLAB_MAX_SEEDS": "2"},
    ),
    Bad(
        "preset-over-host-grid-side",
        BUILDER,
        ("Rows and columns", "7×17", "at most 10×10", "MACLAB_MAX_GRID_SIDE"),
        preset("bottleneck"),
        env={"MACLAB_MAX_GRID_SIDE": "10"},
    ),
    Bad(
        "text-over-host-grid-side",
        BUILDER,
        ("Map as text", "12×12", "at most 10×10"),
        text(TWELVE),
        env={"MACLAB_MAX_GRID_SIDE": "10"},
    ),
    Bad(
        "upload-over-host-size",
        BUILDER,
        ("Upload", "limited to 1 kB"),
        upload("m.txt", b"S" + b"." * 1500 + b"G"),
        env={"MACLAB_MAX_UPLOAD_KB": "1"},
    ),
]
"""The bad inputs (at least 30, of every kind: builder, Train page, links, uploads)."""


def test_the_list_is_long_enough_and_covers_every_kind():
    assert len(BAD_INPUTS) >= 30
    ids = [b.id for b in BAD_INPUTS]
    assert len(set(ids)) == len(ids)
    for prefix in ("text-", "upload-", "link-"):
        assert sum(i.startswith(prefix) for i in ids) >= 8, prefix


def _messages(at) -> list[str]:
    return [e.value for kind in (at.error, at.warning, at.info) for e in kind]


def _says(at, says) -> bool:
    return any(all(s in m for s in says) for m in _messages(at))


class Classroom:
    """One session with a training running at 5 iterations/s (6×6, one seed, a huge budget)."""

    def __init__(self, app_path):
        from mac_core.learning.trainer import warmup

        warmup()  # compiled first: the test waits for the training to move, not for numba
        at = AppTest.from_file(app_path, default_timeout=60)
        at.query_params.update({"map": "paper-6x6", "t_max": "8", "seeds": "1", "budget": "1000000000"})
        at.run()
        at.switch_page(TRAIN).run()
        at.select_slider(key="speed").set_value("5 it/s").run()
        next(b for b in at.button if b.key == "train_start").click().run()
        assert not at.exception, at.exception
        self.at = at
        self.trainer = at.session_state["trainer"]
        self.config = self.trainer.config
        self.worker = at.session_state["worker"]
        assert self.worker.running

    def close(self):
        self.worker.stop()


@pytest.fixture(scope="module")
def classroom():
    # not `from conftest import APP`: in a whole run another folder's conftest module may hold that name
    c = Classroom(str(pathlib.Path(__file__).resolve().parents[1] / "app_script.py"))
    yield c
    c.close()


def _good_state(at) -> dict:
    return {"grid": at.session_state["grid_spec"], "query": dict(at.query_params)}


def _restore_train_controls(at, saved: dict):
    for key, value in saved.items():
        if key in at.session_state and at.session_state[key] != value and key != "speed":
            widget(key, value)(at)


@pytest.mark.parametrize("bad", BAD_INPUTS, ids=lambda b: b.id)
def test_bad_input_is_explained_and_changes_nothing(bad, classroom, app_path, monkeypatch):
    if bad.page == "link" or bad.env:
        for k, v in bad.env.items():
            monkeypatch.setenv(k, v)
        at = AppTest.from_file(app_path, default_timeout=60)
        at.query_params.update(bad.query)
        at.run()
        before = {"grid": PRESETS["paper-10x10"]}  # the grid in use until the user changes it
        at.switch_page(TRAIN if bad.page == "link" else bad.page).run()
        if bad.act is not None:
            bad.act(at)
        assert not at.exception, at.exception
        assert _says(at, bad.says), _messages(at)
        if bad.page == "link":  # nothing trains until the user presses Train
            assert at.session_state["trainer"] is None if "trainer" in at.session_state else True
        else:
            assert at.session_state["grid_spec"] == before["grid"]
        return

    at, tr = classroom.at, classroom.trainer
    at.switch_page(bad.page).run()
    before, saved = _good_state(at), dict(at.session_state["train_saved"])
    samples, t0 = tr.samples(), time.monotonic()
    bad.act(at)
    try:
        assert not at.exception, at.exception
        assert _says(at, bad.says), _messages(at)
        # the last good state: the grid in use, and the URL (written only for settings that can run)
        assert at.session_state["grid_spec"] == before["grid"]
        if bad.page == TRAIN:  # the URL still describes the last settings that can run
            from mac_core.serving.links import config_from_query

            assert config_from_query(dict(at.query_params))[2] == []
            assert at.query_params["map"] == before["query"]["map"]
    finally:  # the next entry starts from good settings even if this one failed
        if bad.page == TRAIN:
            _restore_train_controls(at, saved)
    # the training: the same trainer and config, its worker still running and advancing
    assert at.session_state["trainer"] is tr and tr.config == classroom.config
    assert classroom.worker.running and at.session_state["worker"] is classroom.worker
    while tr.samples() == samples and time.monotonic() - t0 < 30:  # a loaded machine may stall it a while
        time.sleep(0.05)
    assert tr.samples() > samples


def test_a_link_keeps_its_good_settings_and_names_only_the_bad_ones(app_path):
    at = AppTest.from_file(app_path, default_timeout=60)
    at.query_params.update({"map": "paper-6x6", "t_max": "abc", "lr_actor": "0.01", "slip": "0.2", "zzz": "1"})
    at.run()
    at.switch_page(TRAIN).run()
    assert not at.exception
    ss = at.session_state
    assert ss["t_max"] == 16 and ss["lr_actor"] == 0.01
    assert ss["grid_spec"].rows == PRESETS["paper-6x6"].rows and ss["grid_spec"].slip == 0.2
    (warning,) = [w.value for w in at.warning]
    named = [line.split(":")[0] for line in warning.splitlines()[1:]]
    assert named == ["- t_max (T_max)", "- ignored 'zzz'"], warning
    # the notice goes once the user acts (here: Step)
    next(b for b in at.button if b.key == "train_step").click().run()
    at.run()
    assert not any("could not be used" in w.value for w in at.warning)


def test_keys_other_pages_read_are_not_reported():
    from mac_core.serving.links import config_from_query

    assert config_from_query({"projector": "1", "t_max": "8"})[2] == []


def test_a_link_reads_whole_numbers_as_the_host_variables_do():
    from mac_core.serving.links import config_from_query

    cfg, _, problems = config_from_query({"budget": "2,000,000", "t_max": "3.2e1", "record_points": "1_000"})
    assert problems == [] and (cfg.budget, cfg.t_max, cfg.record_points) == (2_000_000, 32, 1_000)


def test_grid_parameters_in_a_link_without_a_map_apply_to_the_grid_in_use(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    at.switch_page(BUILDER).run()
    at.selectbox(key="preset").set_value("maze").run()
    # a second visit does not re-read the URL, so use the reader the page calls on a first visit
    from mac_core.serving.links import config_from_query

    cfg, spec, problems = config_from_query({"slip": "0.3"}, at.session_state["grid_spec"])
    assert problems == [] and spec.rows == PRESETS["maze"].rows and spec.slip == 0.3
    assert cfg.grid_spec() == spec


def test_every_config_field_is_carried_by_a_link_or_reported():
    """A new TrainConfig field must be classified: a control the link carries, or listed as not carried."""
    from dataclasses import fields

    from mac_core.learning.config import TrainConfig
    from mac_core.serving.links import LINK_FIELDS, NOT_IN_LINK, config_from_query

    names = {f.name for f in fields(TrainConfig)}
    assert names == {"map", "seeds", *LINK_FIELDS, *NOT_IN_LINK}
    for name in NOT_IN_LINK:
        _, _, problems = config_from_query({name: "1"})
        assert len(problems) == 1 and problems[0].startswith(name)


def test_several_goals_are_allowed_and_the_builder_says_so(app_path):
    at = AppTest.from_file(app_path, default_timeout=60).run()
    at.switch_page(BUILDER).run()
    at.text_area(key="map_text").set_value("S...G\n.....\n....G").run()
    assert not at.exception and not at.error
    assert at.session_state["grid_spec"].find("G") == [(0, 4), (2, 4)]
    assert any("2 goals" in i.value and "several are allowed" in i.value for i in at.info)
    # what the notice says: the shortest path goes to the nearest goal
    assert next(m.value for m in at.metric if m.label.startswith("Shortest path")) == "4 steps"
    assert "several" in at.text_area(key="map_text").help
