"""Train & compare: MAC and vanilla actor-critic side by side, live, with the exact truth beside them."""

import streamlit as st

from mac_core.experiments import verdict
from mac_core.experiments.protocols import PROTOCOLS, protocol_of
from mac_core.learning.config import FIELD_LABELS as L
from mac_core.learning.config import METHODS, OPTIMIZERS, ROLLOUT_STARTS, SCHEDULES, VARIANTS, TrainConfig
from mac_core.learning.estimators import default_vanilla_rollout, expected_rollout_length
from mac_core.learning.trainer import record_schedule
from mac_core.model.features import FEATURES
from mac_core.presentation import figures, report
from mac_core.serving import links
from ui import downloads, live_feed, live_readout, state, step_view, style
from ui import live_chart as LC
from ui import projector as P
from ui import training as tu
from ui import why as why_ui
from ui import widgets as W

H = TrainConfig.help
LR_GRID = [1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5, 1.0]
T_MAX_GRID = [2**k for k in range(1, 11)]
D = links.DEFAULTS

st.title("Train & compare")

# settings: from a shared link (first visit), a paper preset (theory page), or what this session set last
notice = tu.restore_controls()
with st.container():  # always one element: a notice that goes (on a button) moves no chart below it
    if notice:
        st.warning(notice, icon=":material/link:")
    if st.session_state.get("link_versions_note"):
        st.info(st.session_state["link_versions_note"], icon=":material/history:")
limits = state.limits()

spec = state.current_grid()
for lr_key in ("lr_actor", "lr_critic", "lr_reward", "lr_vanilla"):
    if st.session_state[lr_key] not in LR_GRID and st.session_state[lr_key] != 0:
        LR_GRID = sorted({*LR_GRID, st.session_state[lr_key]})

# -- controls -----------------------------------------------------------------------------------------
left, right = P.settings_and_charts(f"{spec.name or 'custom'} {spec.shape[0]}×{spec.shape[1]}")
with left:
    grid_line = st.empty()  # filled once the buttons have acted: it names the run they leave on screen
    why_ui.grid_note(spec)  # nothing to learn, or trivially easy: said before any training
    st.radio(
        L["method"],
        ["both", *METHODS],
        key="method",
        horizontal=True,
        help=H("method"),
        format_func={"both": "both", "mac": "MAC", "vanilla": "vanilla"}.get,
    )
    st.selectbox(
        "Protocol",
        ["custom", *PROTOCOLS],
        key="protocol",
        on_change=tu.apply_protocol,
        help="Apply a named protocol's settings (they stay editable): paper = Algorithm 1 as written; authors-code "
        "= their levels, AdaGrad for MAC / SGD for vanilla, episodes of 200; fair = one optimiser for both (set "
        "each method's step size yourself, e.g. from the Findings page).",
    )
    st.select_slider(L["t_max"], T_MAX_GRID, key="t_max", help=H("t_max"))
    st.selectbox(L["mlmc_variant"], VARIANTS, key="mlmc_variant", help=H("mlmc_variant"))
    auto_n = default_vanilla_rollout(st.session_state["t_max"], st.session_state["mlmc_variant"])
    mean_n = expected_rollout_length(st.session_state["mlmc_variant"], st.session_state["t_max"])
    USES = lambda: "Train uses" if tu.trainer() is None else "the next run (after Reset) uses"  # noqa: E731
    W.number_box(
        L["vanilla_rollout"] + " (0 = auto)", "vanilla_rollout", *limits.field_range("vanilla_rollout"), step=1,
        help=H("vanilla_rollout"), uses=USES,
    )  # fmt: skip
    W.caption(f"MAC's mean rollout length is {mean_n:.3f} samples; auto N = {auto_n}.")
    fmt = "{:g}".format
    st.select_slider(L["lr_actor"], LR_GRID, key="lr_actor", format_func=fmt, help=H("lr_actor"))
    st.select_slider(L["lr_critic"], LR_GRID, key="lr_critic", format_func=fmt, help=H("lr_critic"))
    st.select_slider(L["lr_reward"], LR_GRID, key="lr_reward", format_func=fmt, help=H("lr_reward"))
    st.select_slider(
        L["lr_vanilla"] + " (all three)",
        [0.0, *LR_GRID],
        key="lr_vanilla",
        help=H("lr_vanilla"),
        format_func=lambda x: "same as MAC" if x == 0 else f"{x:g}",
    )
    st.selectbox(L["schedule"], SCHEDULES, key="schedule", help=H("schedule"))
    st.selectbox(L["optimizer"], OPTIMIZERS, key="optimizer", help=H("optimizer"))
    st.selectbox(L["features"], FEATURES, key="features", help=H("features"))
    st.radio(
        L["rollout_start"],
        ROLLOUT_STARTS,
        key="rollout_start",
        horizontal=True,
        help=H("rollout_start"),
        format_func={"continue": "where the last ended", "restart": "at S, every time"}.get,
    )
    W.number_box(
        L["episode_length"] + " (0 = none)", "episode_length", *limits.field_range("episode_length"), step=50,
        help=H("episode_length"), uses=USES,
    )  # fmt: skip
    for key, step in (("seeds", 1), ("budget", 100_000), ("record_points", 50)):
        # capped by the host (limits), which the help text says
        W.number_box(L[key], key, *limits.field_range(key), step=step, help=H(key) + limits.note(key), uses=USES)
    n_states = int(W.mdp_from_json(spec.to_json()).reachable.sum())
    if n_states > 200:
        points, taus = record_schedule(int(st.session_state["record_points"]), D.tau_points, n_states)
        tau_note = (
            f"τ_mix (dense matrix powers) {taus} of them"
            if taus
            else f"τ_mix not at all (over {W.mx.TAU_MAX_STATES:,} states its dense matrix powers take minutes)"
        )
        W.caption(f"{n_states} states: the exact metrics are recorded {points} times per run, {tau_note}.")
    st.select_slider(
        "Speed",
        tu.SPEEDS,
        key="speed",
        help="Full speed, or a human pace: a few iterations per second, each recorded, with the agent's last rollout drawn on the grid.",
    )

tu.save_controls()
ss = st.session_state
try:
    wanted = TrainConfig(
        map=spec,
        method=ss["method"],
        t_max=int(ss["t_max"]),
        mlmc_variant=ss["mlmc_variant"],
        vanilla_rollout=int(ss["vanilla_rollout"]),
        lr_actor=float(ss["lr_actor"]),
        lr_critic=float(ss["lr_critic"]),
        lr_reward=float(ss["lr_reward"]),
        schedule=ss["schedule"],
        optimizer=ss["optimizer"],
        features=ss["features"],
        rollout_start=ss["rollout_start"],
        episode_length=int(ss["episode_length"]),
        lr_vanilla=float(ss["lr_vanilla"]),
        seeds=tuple(range(int(ss["seeds"]))),
        budget=int(ss["budget"]),
        record_points=int(ss["record_points"]),
    )
    limits.check_config(wanted)
    config_error = ""
except ValueError as e:
    wanted, config_error = None, tu.labelled(str(e))

tu.autostart(wanted, ss["speed"])  # opened from Home's experiments: train at once
if wanted is not None:
    st.query_params.from_dict(links.config_to_query(wanted, spec))
    with left:
        W.caption(f"These settings follow the protocol: **{protocol_of(wanted)}**.")


def buttons() -> bool:
    """The buttons, acting on the session's training; whether its runs had finished before the click."""
    tr = tu.trainer()
    b1, b2, b3, b4 = st.columns(P.BUTTON_ROW if P.on() else 4)
    # -- Train: start, resume, or (after a finished run) a fresh run with the current settings ---------
    finished = tr is not None and tr.done
    if b1.button(
        "Train a fresh run" if finished else "Train",
        key="train_start",
        type="primary",
        width="stretch",
        disabled=wanted is None and tr is None,
        help="Start, or resume after Pause. After a finished run: drop it and train a fresh one "
        "with the current settings (download its results first to keep them).",
    ):
        cfg = tr.config if tr is not None and not (finished and wanted is not None) else wanted
        if finished:
            tu.reset()
            ss["fresh_run_notice"] = f"The last run had finished ({tr.budget:,} samples per run): this is a fresh run."
        tu.start(cfg, ss["speed"])
    if b2.button("Pause", key="train_pause", width="stretch", help="Stop the worker; Train resumes."):
        tu.pause()
    if b3.button(
        "Step",
        key="train_step",
        width="stretch",
        disabled=wanted is None and tr is None,
        help="One iteration of every run (pauses a running training first).",
    ):
        tu.step(tr.config if tr is not None else wanted)
    if b4.button(
        "Reset",
        key="train_reset",
        width="stretch",
        help="Drop the runs; the next Train uses the current settings.",
    ):
        tu.reset()
    return finished


def runs(finished: bool) -> None:
    """Everything the buttons change: notices, the progress readout, the verdict, the live charts, the downloads."""
    tr = tu.trainer()
    grid_line.caption(W.grid_caption(tr.spec if tr is not None else None, spec))
    if config_error:
        st.error(f"These settings cannot run: {config_error}")
    if tr is not None and wanted is not None:
        changes = tu.pending_changes(tr.config, wanted)
        if changes:
            st.info("Changes that apply on **Reset**: " + "; ".join(changes))
    if tu.is_running() and tu.worker().iterations_per_second != tu.iterations_per_second(ss["speed"]):
        tu.start(tr.config, ss["speed"])  # the speed applies at once
    if ss.get("wait_notice"):
        st.warning(ss.pop("wait_notice"), icon=":material/hourglass_empty:")
    if ss.get("worker_error"):
        st.error(f"Training stopped with an error: {ss['worker_error']}")
    step_view.show(tr)  # what the last Step did, in Algorithm 1's lines (gone once the runs move on)

    running = tu.is_running()
    if not running and not finished and tr is not None and tr.done:
        st.rerun()  # the runs finished within this click (a small budget): the buttons of a finished run
    style.quiet_status(running)  # hidden while training; back with the next rerun after Pause, Reset or the end

    throttled = tu.iterations_per_second(ss["speed"]) is not None
    # while training, charts are static images of themselves (no hover layers): cheaper to redraw
    static = running
    feed = tu.feed()  # what the page shows live; the page's poller keeps the readout and the charts up to date
    if feed is None:
        st.info("Press **Train** to start, or **Step** to go one iteration at a time.")
        return
    seed = ss.get("view_seed") if ss.get("view_seed") in tr.config.seeds else tr.config.seeds[0]
    feed.view = live_feed.View(P.on(), ss.get("grid_view") or "policy", seed, throttled)
    pace = feed.pace()
    # while training, a rerun reuses figures younger than half their period (a click reuses any it has, see
    # `tu.live_figure`); paused or finished, every figure is fresh
    fresh = lambda period: 0.5 * period if running else 0.0  # noqa: E731

    charts = feed.charts(pace)

    def draw(key: str, where=None) -> None:
        chart = charts.get(key)
        if chart is not None:
            fig, stamp = tu.live_figure(chart, fresh(chart.period))
            LC.chart(fig, key=key, static=static, where=where, stamp=stamp)

    @st.fragment
    def live_progress():
        """Progress: samples per run, each method's speed and a progress bar, kept up to date by the page's poller
        while training; the poller's last answer (the run ended by itself) reruns this fragment, and it the page."""
        now_running = tu.is_running()
        with st.container(key="progress"):
            if ss.get("fresh_run_notice"):
                st.info(ss["fresh_run_notice"])
            live_readout.show(feed, now_running)
        if running and not now_running:
            st.rerun()  # the worker finished: redraw the buttons and stop polling

    def verdict_and_why():
        """The runs stopped early or collapsed, the verdict and why, redrawn every 5 s while training (less
        often under load): each redraw is a rerun, which costs the browser far more than the feed's updates."""
        for r in tr.runs:
            if r.stop_reason:
                st.warning(f"{figures.LABELS[r.method]} seed {r.seed}: {r.stop_reason}")
            if r.records.collapsed_at:
                st.warning(
                    f"{figures.LABELS[r.method]} seed {r.seed} collapsed at {r.records.collapsed_at:,} samples: its "
                    "exact J fell below 1% of J* (marked × on the chart); a smaller step size usually avoids it."
                )
        table = feed.table()
        # -- the verdict: at the samples per run reached, each method's J/J* over seeds, and who is ahead ----
        with st.container(key="verdict"):
            v = verdict.verdict(table, tr.j_star, live_feed.stopped_runs(tr), tr.j_min, running=not tr.done)
            if v is not None:
                W.md(f"**Verdict at {v.samples:,} samples per run: {v.sentence}.**", help=verdict.RULE)
                W.md("  \n".join(f"{figures.LABELS[m]}: {v.unit} = {e.text()}" for m, e in v.estimates.items()))
                W.md(report.seed_markdown(v))  # each seed's value: what the means above are of
        why_ui.box(tr, table, v)  # why the methods compare so, in its own container under the verdict
        if running and (not tu.is_running() or feed.pace().far_from(pace)):
            st.rerun()  # the run ended, or the server's load changed a lot: redraw at the matching pace

    # two fragments, one with the timer: a fragment drawn again without its timer would keep it in the browser,
    # while the timed one, not drawn once the run has stopped, is dropped with its timer
    @st.fragment(run_every=min(10.0, live_feed.VERDICT_PERIOD * pace.charts))
    def verdict_while_training():
        verdict_and_why()

    @st.fragment
    def verdict_when_stopped():
        verdict_and_why()

    live_verdict = verdict_while_training if running else verdict_when_stopped

    @st.fragment
    def grid_views():
        W.subheader("The learners' grids")
        g1, g2 = st.columns(2)
        view = g1.segmented_control(
            "Show",
            ["policy", "critic value", "visits"],
            default="policy",
            key="grid_view",
            help="Policy arrows sized by π(a|s); the critic's differential value φ(s)ᵀω; how often each state was visited.",
        )
        shown = g2.selectbox("Seed shown", tr.config.seeds, key="view_seed", help="Which seed's learner to draw.")
        feed.view = live_feed.View(P.on(), view or "policy", shown, throttled)
        # side by side; one under the other in projector mode (its larger type needs the width)
        cols = [st.container() for _ in tr.config.methods] if P.on() else st.columns(len(tr.config.methods))
        for col, m in zip(cols, tr.config.methods, strict=True):
            draw(f"grid_{m}", where=col)

    if P.on():  # projector mode: the main chart and the verdict right under the buttons, the progress below
        draw("chart_J")
        live_verdict()
        live_progress()
    else:
        live_progress()
        live_verdict()
        draw("chart_J")
    draw("chart_metrics")
    draw("chart_rollouts")
    grid_views()

    # the files of the runs as they are at the click, made by the server's route (`ui.downloads`): links, so a
    # download reruns nothing
    d1, d2, d3 = st.columns(3)
    d1.link_button(
        P.label("Download results (CSV)"),
        downloads.url(feed, "results"),
        key="dl_csv",
        help="Every recorded point of every run, up to the click.",
    )
    d2.download_button(
        P.label("Download config (JSON)"),
        tr.config.to_json(),
        "mac_lab_config.json",
        "application/json",
        on_click="ignore",
        help="Load it with `python -m mac_core train` or share it.",
        key="dl_config",
    )
    d3.link_button(
        P.label("Download report"),
        downloads.url(feed, "report"),
        key="download_report",
        help="One self-contained HTML file (opens offline): the verdict, the final numbers, the charts, the config "
        "and the `python -m mac_core train` command that reruns it, as the runs are at the click (a few seconds "
        "to make).",
    )


@st.fragment
def runs_column():
    """The buttons' column: a click reruns it alone, not the settings beside it (neither the server nor the
    browser redraws the settings' widgets). The live charts' own timed redraws run outside `tu.CLICK_RUN`."""
    ss[tu.CLICK_RUN] = True
    try:
        finished = buttons()
        with tu.drawing_turns():
            runs(finished)
    finally:
        ss[tu.CLICK_RUN] = False


with right:
    runs_column()
