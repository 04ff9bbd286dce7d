"""The authors' networks (features "mlp"): backprop, the exact ∇J of the network policy, the compiled learner
against the readable one, the trainer's records, round trips through config, link and save file, learning."""

import json

import numpy as np
import pytest

from mac_core.learning import learner_state as S
from mac_core.learning import network_kernel as NK
from mac_core.learning import network_learner as NL
from mac_core.learning.config import ConfigError, LearnerConfig, TrainConfig
from mac_core.learning.trainer import Trainer
from mac_core.model import features as F
from mac_core.model import network
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.serving import links
from mac_core.truth import exact

MIXED = GridSpec.from_text("S..#.\n.H.~.\n.#...\n...~G", slip=0.2, trap_reward=-0.5, stick=0.6)
SIX = TabularMDP.from_grid(PRESETS["paper-6x6"])

CONFIGS = [
    LearnerConfig(features="mlp"),
    LearnerConfig(features="mlp", method="vanilla"),
    LearnerConfig(features="mlp", t_max=8, mlmc_variant="reference-code", optimizer="adagrad"),
    LearnerConfig(features="mlp", method="vanilla", vanilla_rollout=5, optimizer="adagrad-mac"),
    LearnerConfig(features="mlp", optimizer="adagrad-mac", lr_actor=0.05, lr_critic=0.05, lr_reward=0.05),
    LearnerConfig(features="mlp", schedule="theory", lr_actor=0.5),
    LearnerConfig(features="mlp", critic_radius=2.0, lr_critic=0.5),  # the projection binds
    LearnerConfig(features="mlp", rollout_start="restart", t_max=16),
    LearnerConfig(features="mlp", episode_length=7, t_max=16),
    LearnerConfig(features="mlp", episode_length=5, method="vanilla", vanilla_rollout=4, rollout_start="restart"),
]


def _label(cfg):
    return f"{cfg.method}-{cfg.mlmc_variant}-{cfg.schedule}-{cfg.optimizer}-R{cfg.critic_radius}-{cfg.rollout_start}-L{cfg.episode_length}"


# -- the network -------------------------------------------------------------------------------------------
def test_inputs_and_initialisation_are_the_authors():
    X = F.features(SIX, "mlp")
    assert X.shape == (SIX.n_states, 4)
    goal = np.flatnonzero(SIX.kinds == "G")[0]
    np.testing.assert_array_equal(X[0], [0, 0, *SIX.coords[goal]])
    np.testing.assert_array_equal(X[:, :2], SIX.coords)
    a, c = network.init_actor(3, 5), network.init_critic(3)
    assert a.size == network.n_params(4, 5) == 4 * 64 + 64 + 64 * 64 + 64 + 5 * 64 + 5
    assert c.size == network.n_params(4, 1)
    W1, b1, W2, b2, W3, b3 = network.unpack(a, 4, 5)
    weights = np.concatenate([W1.ravel(), W2.ravel(), W3.ravel()])
    assert abs(weights.std() - network.INIT_STD) < 0.05 * network.INIT_STD  # N(0, 0.001²), 4,672 draws
    assert np.abs(b2).max() <= 1 / 8 and np.abs(b1).max() <= 1 / 2  # U(±1/√fan_in)
    C2 = network.unpack(c, 4, 1)[2]
    assert np.abs(C2).max() <= 1 / 8 and C2.std() > 0.05  # torch's default U(±1/√64): std 1/(8√3) ≈ 0.072
    np.testing.assert_array_equal(network.init_actor(3, 5), a)  # a seed's networks, for both methods
    assert not np.array_equal(network.init_actor(4, 5), a)


def test_inputs_need_a_grid():
    bare = TabularMDP(np.ones((2, 1, 2)) / 2, np.zeros((2, 1)), [1.0, 0.0])
    with pytest.raises(ValueError, match="'mlp' features need a grid"):
        F.features(bare, "mlp")


def test_backprop_is_the_derivative_of_forward():
    rng = np.random.default_rng(0)
    X = F.features(SIX, "mlp")[:7]
    p = network.init_params(rng, 4, 5, 0.3)  # larger weights than at the start: every layer matters
    G = rng.normal(size=(7, 5))
    out, cache = network.forward(p, X, 5)
    grad = network.backward(p, X, cache, G)
    for _ in range(5):
        v = rng.normal(size=p.size)
        eps = 1e-6
        num = (
            np.sum(G * network.forward(p + eps * v, X, 5)[0]) - np.sum(G * network.forward(p - eps * v, X, 5)[0])
        ) / (2 * eps)
        assert abs(num - grad @ v) <= 1e-6 * max(1.0, abs(num)), (num, grad @ v)


# -- the exact gradient of the network policy ---------------------------------------------------------------
@pytest.mark.parametrize("grid", ["paper-6x6", "mixed"])
def test_exact_gradient_of_the_network_policy_by_finite_differences(grid):
    """∇_θ J = backprop of d π (Q − V) through the actor (the policy-gradient theorem), against central
    differences of the exact J along random directions. Central differences with step 1e-5 err by
    O(1e-10 · J''') plus rounding (J is solved to ~1e-15): agreement to 1e-6 of the gradient's scale."""
    mdp = TabularMDP.from_grid(MIXED if grid == "mixed" else PRESETS[grid])
    X = F.features(mdp, "mlp")
    rng = np.random.default_rng(1)
    theta = network.init_params(rng, 4, mdp.n_actions, 0.2)  # a policy far from uniform

    def J(p):
        return exact.average_reward(mdp, exact.softmax(network.policy_logits(p, X, mdp.n_actions)))

    grad = exact.network_gradient(mdp, theta, X)
    scale = np.linalg.norm(grad)
    assert scale > 1e-6
    for _ in range(4):
        v = rng.normal(size=theta.size)
        v /= np.linalg.norm(v)
        eps = 1e-5
        num = (J(theta + eps * v) - J(theta - eps * v)) / (2 * eps)
        assert abs(num - grad @ v) <= 1e-6 * scale, (num, grad @ v, scale)
    # along the gradient itself the slope is its norm
    u = grad / scale
    assert abs((J(theta + 1e-5 * u) - J(theta - 1e-5 * u)) / 2e-5 - scale) <= 1e-6 * scale


def test_trainer_records_are_of_the_policy_and_values_the_networks_give():
    cfg = TrainConfig(map=MIXED, features="mlp", seeds=(0, 1), budget=4_000, record_points=20, tau_points=20)
    tr = Trainer(cfg)
    tr.advance(4_000)
    t = tr.table()
    assert len(set(t["J"][t["samples"] == 0])) == 2  # each seed starts from its own networks
    for run in tr.runs:
        rec = run.records.columns
        logits = tr.policy_logits(run.state.theta)
        pi = exact.softmax(logits)
        diag = exact.diagnose(tr.mdp, logits)
        V = tr.critic_values(run.state.omega)
        np.testing.assert_allclose(rec["J"][-1], diag.J, rtol=1e-9, atol=1e-12)
        grad = exact.network_gradient(tr.mdp, run.state.theta, tr.phi)
        np.testing.assert_allclose(rec["grad_norm"][-1], np.linalg.norm(grad), rtol=1e-8, atol=1e-14)
        crit = exact.critic_error(tr.mdp, pi, F.one_hot(tr.mdp.n_states), V)
        np.testing.assert_allclose(rec["critic_error"][-1], crit, rtol=1e-8, atol=1e-12)
        assert rec["tau_mix"][-1] == exact.mixing_time(tr.mdp, pi)


# -- the compiled learner against the readable one ---------------------------------------------------------
def _assert_same(a: S.LearnerState, b: S.LearnerState):
    """Bit for bit: the readable learner fixes the order of every sum (`network.layer`, `backprop`)."""
    for name in ("theta", "omega", "actor_accum", "critic_accum", "rng"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("eta", "h_sq_sum", "reward_sum"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("state", "t", "samples", "last_path_len", "status", "episode_samples"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("visits", "rollout_counts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.last_path[: a.last_path_len], b.last_path[: b.last_path_len])


def _both(mdp, cfg, iters, seed, chunks=None):
    X = F.features(mdp, "mlp")
    ref = S.init_state(mdp, cfg, X, seed=seed, net_seed=seed)
    fast = S.init_state(mdp, cfg, X, seed=seed, net_seed=seed)
    assert NL.run(mdp, cfg, X, ref, 10**12, iters) == ref.t
    work = NK.workspace(mdp, cfg, X)
    for n in chunks or [iters]:
        NK.run_fast(mdp, cfg, X, fast, 10**12, n, work)
    return ref, fast


@pytest.mark.parametrize("grid", ["paper-6x6", "mixed"])
@pytest.mark.parametrize("cfg", CONFIGS, ids=_label)
def test_compiled_equals_readable(grid, cfg):
    mdp = TabularMDP.from_grid(MIXED if grid == "mixed" else PRESETS[grid])
    ref, fast = _both(mdp, cfg, 400, seed=11)
    _assert_same(ref, fast)
    assert ref.status == 0 and ref.t == 400
    assert np.abs(ref.theta - network.init_actor(11, mdp.n_actions)).max() > 1e-6  # it moved


def test_compiled_in_chunks_is_one_call_bit_for_bit():
    mdp = TabularMDP.from_grid(MIXED)
    cfg = LearnerConfig(features="mlp", optimizer="adagrad", episode_length=9)
    _, one = _both(mdp, cfg, 600, seed=13)
    _, chunked = _both(mdp, cfg, 600, seed=13, chunks=[1, 2, 97, 300, 200])
    for name in ("theta", "omega", "actor_accum", "critic_accum", "rng", "visits"):
        np.testing.assert_array_equal(getattr(one, name), getattr(chunked, name), err_msg=name)
    assert (one.eta, one.samples, one.state) == (chunked.eta, chunked.samples, chunked.state)


def test_divergence_stops_both_paths_identically_with_a_reason():
    cfg = LearnerConfig(features="mlp", lr_actor=1e3, lr_critic=1e3, lr_reward=1e3, critic_radius=1e12)
    ref, fast = _both(SIX, cfg, 3000, seed=14)
    _assert_same(ref, fast)
    assert fast.status in (S.STATUS_NONFINITE, S.STATUS_EXPLODED) and fast.t < 3000
    assert np.isfinite(fast.theta).all() and np.isfinite(fast.omega).all()
    why = NL.explain_divergence(SIX, cfg, F.features(SIX, "mlp"), fast)
    assert "diverged at sample" in why and "step size" in why


# -- config, link, save file, CLI ----------------------------------------------------------------------------
def test_config_link_and_json_round_trips():
    cfg = TrainConfig(map="paper-6x6", features="mlp", seeds=(0, 1), budget=2_000, record_points=20)
    assert TrainConfig.from_json(cfg.to_json()) == cfg
    spec = cfg.grid_spec()
    q = links.config_to_query(cfg, spec)
    assert q["features"] == "mlp"
    back, _, problems = links.config_from_query(q)
    assert not problems and back.features == "mlp"
    assert "two-layer ReLU" in TrainConfig.help("features")
    with pytest.raises(ConfigError, match="features"):
        TrainConfig(features="mlp2")


def test_saved_training_resumes_bit_for_bit():
    cfg = TrainConfig(map="paper-6x6", features="mlp", seeds=(3,), budget=6_000, record_points=20, tau_points=2)
    a = Trainer(cfg)
    a.advance(2_500)
    text = a.to_json()
    b = Trainer.from_json(text)
    assert json.loads(text)["runs"][0]["state"]["theta"] == a.runs[0].state.theta.tolist()
    a.advance(6_000)
    b.advance(6_000)
    for ra, rb in zip(a.runs, b.runs, strict=True):
        np.testing.assert_array_equal(ra.state.theta, rb.state.theta)
        np.testing.assert_array_equal(ra.state.omega, rb.state.omega)
        for c in ("samples", "J", "grad_norm", "critic_error"):
            assert ra.records.columns[c] == rb.records.columns[c], c


def test_cli_trains_with_the_networks(tmp_path):
    import csv
    import subprocess
    import sys

    args = ["train", "--map", "paper-6x6", "--features", "mlp", "--budget", "2000", "--seeds", "0"]
    out = subprocess.run(
        [sys.executable, "-m", "mac_core", *args, "--record-points", "20", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader((tmp_path / "train.csv").open()))
    assert {r["method"] for r in rows} == {"mac", "vanilla"} and len(rows) >= 40
    assert '"features": "mlp"' in (tmp_path / "train.config.json").read_text()


def test_sweep_takes_the_option_one_value_at_a_time():
    from mac_core.experiments.sweep import expand

    runs = expand({"map": ["paper-6x6"], "features": ["mlp"], "method": ["mac"]}, seeds=[0, 1])
    assert [r["config"]["features"] for r in runs] == ["mlp", "mlp"]
    tabular = expand({"map": ["paper-6x6"], "method": ["mac"]}, seeds=[0, 1])
    assert {r["run_id"] for r in runs}.isdisjoint(r["run_id"] for r in tabular)  # resumes never mix them
    with pytest.raises(ConfigError, match="features: one value per sweep"):
        expand({"map": ["paper-6x6"], "features": ["tabular", "mlp"]}, seeds=[0])


# -- learning ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "method, optimizer, lr, at_least",
    [("vanilla", "sgd", 0.01, 0.9), ("mac", "sgd", 0.001, 0.7)],
)
def test_the_networks_learn_paper_6x6(method, optimizer, lr, at_least):
    """paper-6x6, T_max 8, 300k samples, seeds 0-2, from the authors' initial networks (J ≈ 0.05 J*).
    Measured on these seeds: vanilla (SGD, lr 0.01) 0.980-0.987 J*, MAC (SGD, lr 0.001) 0.775-0.800 J*
    (about a policy that goes down and right everywhere, which the output layer's biases alone can hold;
    MAC's ±1 MLMC weights on parameters that every state shares make larger steps collapse some seeds to
    J = 0). The thresholds sit below the worst seed by 0.075-0.08 J*, far above the start (≈ 0.05 J*) and a
    collapsed policy (J = 0): the test fails if the networks do not learn, not if a seed is a little slower."""
    X = F.features(SIX, "mlp")
    j_star = exact.optimal_average_reward(SIX)[0]
    for seed in (0, 1, 2):
        cfg = LearnerConfig(
            features="mlp", method=method, optimizer=optimizer, t_max=8, lr_actor=lr, lr_critic=lr, lr_reward=lr
        )
        st = S.init_state(SIX, cfg, X, seed=seed, net_seed=seed)
        start = exact.average_reward(SIX, exact.softmax(network.policy_logits(st.theta, X, 5)))
        NK.run_fast(SIX, cfg, X, st, 300_000, 10**12)
        j = exact.average_reward(SIX, exact.softmax(network.policy_logits(st.theta, X, 5)))
        assert st.status == 0
        assert start < 0.2 * j_star and j >= at_least * j_star, (seed, start / j_star, j / j_star)


def test_a_saturated_network_policy_is_recorded_not_raised():
    """Network logits share their biases, so a collapsing run saturates every state's softmax at once. Here
    every state stays with probability 1 − 4e-18 (= 1.0 in floating point), leaks e^-40 to the left and never
    moves right or down (e^-800 = 0): the cells of column 0 are absorbing, the others transient, and the
    transient system I − P_TT has a zero row (1 − 1.0) in floating point. The record still comes (least squares
    where the solve fails), finite: a saturated network never stops a training with a traceback."""
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    logits = np.full((mdp.n_states, 5), -800.0)
    logits[:, 0], logits[:, 3] = 40.0, 0.0  # stay, and a leak to the left
    rec = Trainer(TrainConfig(map="paper-6x6", seeds=(0,), budget=1_000, record_points=20)).recorder
    J, g, crit, tau = rec(logits, np.zeros(mdp.n_states), True, 1000)
    assert np.isfinite([J, g, crit]).all() and J == 0.0
    assert exact.diagnose(mdp, logits).J == 0.0


def test_the_study_plan_takes_the_networks():
    from mac_core.experiments.study import plan

    steps = plan(quick=True, features="mlp")
    assert steps and all(step["options"]["features"] == ["mlp"] for step in steps)
    tabular = plan(quick=True)  # the tabular parts as they were; part N is part A with the networks
    assert all("features" not in step["options"] for step in tabular if step["part"] != "N")
    part_n = [step for step in tabular if step["part"] == "N"]
    assert part_n and all(step["options"]["features"] == ["mlp"] for step in part_n)
    assert [s["options"] for s in part_n] == [s["options"] for s in steps if s["part"] == "A"]


def test_the_train_page_steps_and_draws_the_networks(app_path):
    """A link with features=mlp opens the Train page with the networks; Step trains them; the learners'
    grids (policy and critic value) are drawn from the networks' tables."""
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(app_path, default_timeout=120)
    at.query_params.update({"map": "paper-6x6", "features": "mlp", "v": "2"})
    at.run()
    at.switch_page("app_pages/train.py").run()
    assert not at.exception, at.exception
    assert at.session_state["features"] == "mlp"
    next(b for b in at.button if b.key == "train_step").click().run()
    assert not at.exception, at.exception
    tr = at.session_state["trainer"]
    assert tr.mlp and all(r.state.t == 1 for r in tr.runs)
    for view in ("policy", "critic value"):
        at.session_state["grid_view"] = view
        at.run()
        assert not at.exception, at.exception


def test_bench_writes_the_networks_figure():
    """`python -m mac_core bench --markdown` gives the networks' samples/s (no timing here: given figures)."""
    from test_bench import FIGURES

    from mac_core import bench

    nets = {"mac/sgd": (1.0e5, 2.5e5), "mac/adagrad": (1.0e5, 2.1e5), "vanilla/sgd": (1.0e5, 1.4e5)}
    nets["vanilla/adagrad"] = (1.0e5, 2.3e5)
    md = bench.markdown({**FIGURES, "networks": nets}, "python -m mac_core bench --markdown")
    rows = [line for line in md.splitlines() if "authors' networks" in line]
    assert len(rows) == 2 and "250 k | 140 k" in rows[0] and "210 k | 230 k" in rows[1]
    assert "authors' networks" not in bench.markdown(FIGURES, "python -m mac_core bench --markdown")


def test_the_readable_run_takes_the_networks():
    from mac_core.learning import learners as L

    cfg = LearnerConfig(features="mlp")
    X = F.features(SIX, "mlp")
    a, b = S.init_state(SIX, cfg, X, seed=2, net_seed=2), S.init_state(SIX, cfg, X, seed=2, net_seed=2)
    L.run(SIX, cfg, X, a, 10**9, 30)
    NL.run(SIX, cfg, X, b, 10**9, 30)
    _assert_same(a, b)
