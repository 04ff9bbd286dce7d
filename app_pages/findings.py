"""Findings: the reproduction study's verdicts, figures and table, each headline one click from Train & compare."""

import streamlit as st

from mac_core.experiments import robustness, study
from mac_core.presentation import networks_report, robustness_report, study_report
from mac_core.presentation.lessons import LESSONS
from ui import lessons as ul
from ui import training as tu
from ui import widgets as W

st.title("Findings: when does MAC beat vanilla actor-critic?")
findings = study.read_findings()
if not findings:
    st.info("No study table yet: run `python -m mac_core study` to make it.")
    st.stop()

W.md(
    """
The study trains MAC and vanilla AC (tabular, exact J) on the paper's grids under three **protocols** — `paper`
(Algorithm 1 as written), `authors-code` (their levels, optimisers and episodes), `fair` (one optimiser, each
method at its own best step size, tuned on other seeds) — and three **formulations**, which differ only in
where a rollout starts: *continue* (where the last one ended: the paper), *episodes* of 200 samples (the
authors' code), *restart* (every rollout from the start cell S, as a simulator that can only be reset). The
regime map then asks the same question on grids that mix ever more slowly. Every number below comes from
the study's table (`mac_core/data/findings.csv`, made by `python -m mac_core study`; see REPRODUCTION.md).
"""
)


def _set_up_lesson(i: int, k: int) -> None:
    """Follow lesson i's step k (its guide in the sidebar) and set up its experiment."""
    ul.go_to(i, k)
    ul.prepare(LESSONS[i].steps[k])


W.subheader("Headlines")
W.caption(
    "Verdict rule: 'MAC ahead' or 'vanilla ahead' when the 95% intervals of final J/J* over seeds do not "
    "overlap, else 'no clear difference'. *Open* loads the experiment into Train & compare with the study's "
    "settings, step sizes and seeds: Train then gives the headline's numbers."
)
for i, row in enumerate(study_report.headlines(findings)):
    text, button = st.columns([5, 1], vertical_alignment="center")
    W.md(study_report.sentence(row), where=text)
    if button.button("Open", key=f"findings_open_{i}", help="Open this experiment in Train & compare"):
        tu.open_in_train(study.finding_config(row))
    lesson = study_report.restart_lesson(row)
    if lesson is not None:
        li, lk, _ = lesson
        step = LESSONS[li].steps[lk]
        if button.button(
            f"Lesson {li + 1}.{lk + 1}",
            key=f"findings_lesson_{i}",
            icon=":material/school:",
            help=f"Lesson {li + 1}, step {lk + 1} ({step.title}): from S with T_max {step.train.t_max}, which "
            "reaches the goal, in Train & compare, with the lesson's guide",
            on_click=_set_up_lesson,
            args=(li, lk),
        ):
            ul.open_page(step)

W.subheader("Where MLMC pays: the regime map")
maps = {
    "B": "part B: paper and slow grids, 1M samples",
    "B′": "part B′: restart, 3M samples",
    "C": "part C: paper grids and grids with a near goal, 3M samples",
}
part = st.radio(
    "Regime map",
    [p for p in maps if any(f["part"] == p for f in findings)],
    format_func=maps.get,
    horizontal=True,
    key="findings_regime_part",
    help="Part B: the paper's grids and slow corridors, where many runs never reach 0.9 J* within 1M samples (the "
    "triangles are bounds). Part C: the paper's grids and grids whose goal is five steps from S but whose chains "
    "mix slowly (side rooms, plain or sticky, and four-rooms with its goal near S), every setting at every step "
    "size, 3M samples per run: ratios where part B had bounds.",
)
st.plotly_chart(study_report.regime_figure(findings, part), width="stretch", key="findings_regime")
W.caption(
    "One marker per grid and formulation: the best vanilla setting's median samples to 0.9 J* divided by the "
    "best MAC setting's (to 0.5 J* where neither reached 0.9). Triangles are bounds: ▲ vanilla never got there "
    "within the budget, ▼ MAC never did. Hover for the settings."
)
st.info(study_report.episodes_cut(), icon=":material/warning:")

W.subheader("The paper's grids: protocols × formulations")
grid = st.radio("Grid", list(study.PAPER_GRIDS), horizontal=True, key="findings_grid", help="The paper's two grids.")
factor = st.radio(
    "Budget",
    [1, 5],
    format_func={1: "the paper's", 5: "5× the paper's"}.get,
    horizontal=True,
    key="findings_budget",
    help="Samples per run: the paper's (3M on 6×6, 4M on 10×10) or five times that.",
)
st.plotly_chart(study_report.protocols_figure(findings, grid, factor), width="stretch", key="findings_protocols")

W.subheader("Every finding")
rows = [
    {k: f[k] for k in ("part", "map", "protocol", "formulation", "budget", "verdict")}
    | {
        "MAC": f"{f['mac_setting']} @ {float(f['mac_lr']):g}: {float(f['mac_final']):.3f} ± {float(f['mac_final_ci']):.3f}",
        "vanilla": f"{f['vanilla_setting']} @ {float(f['vanilla_lr']):g}: {float(f['vanilla_final']):.3f} ± "
        f"{float(f['vanilla_final_ci']):.3f}",
    }
    for f in findings
]
st.dataframe(rows, width="stretch", hide_index=True, key="findings_table")
labels = [f"{f['part']} · {f['map']} · {f['protocol']} · {f['formulation']} · {int(f['budget']):,}" for f in findings]
pick = st.selectbox(
    "Open a finding",
    range(len(findings)),
    format_func=labels.__getitem__,
    key="findings_pick",
    help="Any row of the table, side by side in Train & compare.",
)
if st.button("Open in Train & compare", key="findings_open_pick", type="primary"):
    tu.open_in_train(study.finding_config(findings[pick]))

W.subheader("One setting for every grid: when τ_mix is unknown")
robust = robustness.read_table(study.ROBUSTNESS_CSV)
if not robust:
    st.info("No robustness table yet: run `python -m mac_core study` (part C) to make it.")
else:
    W.md(robustness_report.PROMISE + " The setting is chosen on the tuning seeds (the least worst-case slowdown):")
    for form in robustness_report.FORMULATIONS:
        line = robustness_report.verdict_sentence(robust, form)
        if line:
            W.md(f"- {line}")
    st.plotly_chart(robustness_report.robustness_figure(robust), width="stretch", key="findings_robustness")
    W.caption(
        "Slowdown: a setting's samples to 0.9 J* (geometric mean over the report seeds; a seed that never got "
        "there counts at the budget) over the best of either method on that grid; where nothing got there, "
        "final J/J* decides. Filled dots: the geometric mean over the grids with its 95% interval over seeds; "
        "rings: the worst grid; large dots: the setting each method is given. Hover for the figures."
    )

W.subheader("The authors' networks: does function approximation change the verdicts?")
networks = networks_report.pairs(findings, study.read_findings(study.NETWORK_FINDINGS_CSV))
if not networks:
    st.info(
        "No networks' findings yet: run `python -m mac_core study --parts N --findings mac_core/data/findings.csv` "
        "to make them (part A with the authors' networks, written beside the findings table)."
    )
else:
    W.md(networks_report.verdict_sentence(networks))
    W.caption(
        f"Part A again with the authors' two-layer ReLU actor and critic (features = mlp), at "
        f"{networks_report.budgets(networks)}; "
        "J/J* at the budget: the mean over seeds and its 95% interval; a run collapsed when its exact J fell "
        "below 1% of J*. Pick a setting to open it in Train & compare with the networks."
    )
    st.dataframe(networks_report.table_rows(networks), width="stretch", hide_index=True, key="findings_networks")
    pick_net = st.selectbox(
        "Open a networks' finding",
        range(len(networks)),
        format_func=lambda i: (
            " · ".join(str(networks[i][k]) for k in ("map", "protocol", "formulation"))
            + f" · {networks[i]['budget']:,}"
        ),
        key="findings_pick_networks",
        help="Any row of the networks' table, side by side in Train & compare, with the networks.",
    )
    if st.button("Open in Train & compare", key="findings_open_networks"):
        tu.open_in_train(study.finding_config(networks[pick_net]))
