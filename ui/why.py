"""The Train page's why: the sentence under the verdict (`box`) and the note on a grid with nothing to learn
(`grid_note`), both written by `mac_core.presentation.why`."""

from __future__ import annotations

import streamlit as st

from mac_core.experiments.verdict import Verdict
from mac_core.learning.trainer import Trainer
from mac_core.model.grid import GridSpec
from mac_core.presentation import why

from . import training as tu
from . import widgets as W


@st.cache_data(max_entries=64, show_spinner=False)
def _gains(spec_json: str) -> tuple[float, float] | None:
    """The least and largest average reward of the grid's policies (None: not certified)."""
    return why.gains(W.mdp_from_json(spec_json))


def gains(tr: Trainer) -> tuple[float, float] | None:
    if tr.custom_mdp:
        return tu.cached("gains", id(tr), lambda: why.gains(tr.mdp))
    return _gains(tr.spec.to_json())


def grid_note(spec: GridSpec) -> None:
    """A note under the grid's name when the grid is degenerate (nothing to learn) or trivially easy."""
    note = why.grid_note(spec, _gains(spec.to_json()))
    if note:
        st.info(note, icon=":material/info:")


def box(tr: Trainer, table: dict, v: Verdict | None) -> None:
    """The why of the verdict `v`, in its own container (key `why`), right under the verdict's."""
    with st.container(key="why"):
        sentence = why.why(tr.config, tr.mdp, v, table, tr.j_star, gains(tr))
        if sentence:
            W.md(
                f"**Why.** {sentence}",
                help="Written from this run's config, grid and records: where rollouts start, the distance from S "
                "to the goal against vanilla's N and MAC's rollouts, τ_mix, the step sizes, collapses, seeds and "
                "samples.",
            )
