"""The learner against the exact maths: a hand-worked MAC iteration with a nonzero actor step, the mean of h
from d_θ against ∇J, the frozen-actor critic against the TD fixed point, the rollout lengths against E[N].

Statistical tests use fixed seeds and tolerances from the variance (CLT), and each asserts that it has the
power to see a mistake (the quantity tested is many standard errors away from what a plausible mistake gives).
"""

import math

import numpy as np
import pytest
from small_mdps import two_state

from mac_core.learning import estimators as E
from mac_core.learning import kernels as K
from mac_core.learning import learner_state as S
from mac_core.learning import learners as L
from mac_core.learning.config import LearnerConfig
from mac_core.model import features as F
from mac_core.model.grid import GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact


def _noisy_two_state():
    """Two states, two actions, every transition stochastic and rewards on all four pairs: V and ∇J nonzero."""
    P = np.array([[[0.8, 0.2], [0.3, 0.7]], [[0.4, 0.6], [0.9, 0.1]]])
    R = np.array([[0.2, 1.0], [-0.5, 0.4]])
    return TabularMDP(P, R, [1.0, 0.0])


# -- a MAC iteration by hand, with a nonzero h ------------------------------------------------------------------
def test_one_mac_iteration_by_hand_with_two_actions():
    """T_max 4, "paper" levels: u = 0.6 gives J = 2 (P(J <= 1) = 0.5 <= u < P(J <= 2) = 0.75), N = 4, weights
    l^0 + 4 (l^2 - l^1) = 0·x_0 - x_1 + x_2 + x_3. θ = 0 (π = ½, ½), ω = (0.2, -0.1), η = 0.1.

    Actions by inversion, a = [u >= π(0|s)] = [u >= 0.5]: u = 0.7, 0.2, 0.9, 0.8 give a = 1, 0, 1, 1, so the
    path is 0 -1-> 1 -0-> 1 -1-> 0 -1-> 1 with rewards 1, 0, 0, 1, and δ_i = r_i - η + ω(s_{i+1}) - ω(s_i):
        δ_0 = 1 - 0.1 - 0.1 - 0.2 = 0.6    δ_1 = 0 - 0.1 - 0.1 + 0.1 = -0.1
        δ_2 = 0 - 0.1 + 0.2 + 0.1 = 0.2    δ_3 = 1 - 0.1 - 0.1 - 0.2 = 0.6
    f = Σ w_i (r_i - η) = -(-0.1) + (-0.1) + 0.9 = 0.9
    g = Σ w_i δ_i φ(s_i): state 1 gets -1·(-0.1) + 0.2 = 0.3, state 0 gets 0.6        -> g = (0.6, 0.3)
    h = Σ w_i δ_i (e_{a_i} - π(·|s_i)): state 1 gets 0.1·(½, -½) + 0.2·(-½, ½) = (-0.05, 0.05),
                                          state 0 gets 0.6·(-½, ½) = (-0.3, 0.3)
    With γ = 0.5, β = 0.2, α = 0.1: η' = 0.1 + 0.5·0.9 = 0.55, ω' = (0.32, -0.04), θ' = 0.1 h.
    """
    mdp = two_state()
    cfg = LearnerConfig(t_max=4, mlmc_variant="paper", lr_actor=0.1, lr_critic=0.2, lr_reward=0.5)
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi)
    st.omega[:] = [0.2, -0.1]
    st.eta = 0.1
    u = [0.6, 0.7, 0.5, 0.2, 0.5, 0.9, 0.5, 0.8, 0.5]  # level, then (action, outcome) per step
    assert L.run(mdp, cfg, phi, st, 100, 1, uniforms=u) == 1
    assert st.last_path[: st.last_path_len].tolist() == [0, 1, 1, 0, 1]
    assert st.samples == 4 and st.rollout_counts[4] == 1 and st.state == 1
    assert st.eta == pytest.approx(0.55, abs=1e-15)
    np.testing.assert_allclose(st.omega, [0.32, -0.04], rtol=0, atol=1e-15)
    np.testing.assert_allclose(st.theta, [[-0.03, 0.03], [-0.005, 0.005]], rtol=0, atol=1e-15)
    assert st.h_sq_sum == 0.0  # Σ‖h‖² is kept only for the 'theory' schedule
    assert st.visits.tolist() == [2, 2] and st.reward_sum == 2.0


# -- E[h] from d_θ with the exact critic is ∇J ------------------------------------------------------------------
def _mean_h(mdp, cfg, theta, iters, seed):
    """h of `iters` independent iterations, each from s ~ d_θ with ω = V and η = J (α = 1, SGD: h = θ' - θ;
    θ, ω, η are reset before each)."""
    phi = F.features(mdp, "tabular")
    pi = exact.softmax(theta)
    d = exact.stationary_distribution(mdp, pi)
    V, _ = exact.differential_values(mdp, pi)
    J = exact.average_reward(mdp, pi)
    rng = np.random.default_rng(seed)
    work = K.workspace(mdp, cfg, phi)
    hs = np.empty((iters, *theta.shape))
    st = S.init_state(mdp, cfg, phi, seed=seed)  # one stream: its uniforms are independent across iterations
    starts = rng.choice(mdp.n_states, p=d, size=iters)
    for k in range(iters):
        st.state = int(starts[k])
        st.theta[:] = theta
        st.omega[:] = V
        st.eta = J
        if k < 20:  # the readable learner itself, on a few (the kernel is tested equal to it bit for bit)
            L.run(mdp, cfg, phi, st, 10**9, 1)
        else:
            K.run_fast(mdp, cfg, phi, st, 10**9, 1, work)
        hs[k] = st.theta - theta
    return hs


@pytest.mark.parametrize(
    "cfg",
    [
        LearnerConfig(method="vanilla", vanilla_rollout=1, lr_actor=1.0),
        # from d_θ every sample has the law of the first, so every level mean E[l^j] is ∇J: the MLMC mean
        # E[l^{j_max}] (Prop. 3.1, "paper") is ∇J, and so is "reference-code"'s l^0 + (l^{j_max} - l^0)/(1 - 2^-j_max)
        LearnerConfig(method="mac", t_max=4, mlmc_variant="paper", lr_actor=1.0),
        LearnerConfig(method="mac", t_max=4, mlmc_variant="reference-code", lr_actor=1.0),
    ],
    ids=["vanilla-N1", "mac-paper", "mac-reference-code"],
)
def test_mean_h_from_stationarity_is_the_policy_gradient(cfg):
    mdp = _noisy_two_state()
    theta = np.array([[0.3, -0.4], [-0.2, 0.5]])
    grad = exact.policy_gradient(mdp, theta)
    hs = _mean_h(mdp, cfg, theta, 20_000, seed=7)
    mean = hs.mean(axis=0)
    se = hs.std(axis=0, ddof=1) / math.sqrt(len(hs))
    z = np.abs(mean - grad) / se
    assert z.max() < 4.5, (mean, grad, se)  # 4 coordinates: P(any |Z| > 4.5) < 3e-5
    assert np.abs(grad).max() > 10 * se.max()  # a zero (or sign-flipped) gradient would be seen


# -- with the actor frozen: ω → the TD fixed point (up to a constant), η → J ------------------------------------
@pytest.mark.parametrize("features", ["tabular", "coords"])
def test_frozen_actor_critic_converges_to_the_td_fixed_point(features):
    """α = 1e-300: θ + α h == θ in floating point (|θ| ~ 1), so the actor is frozen exactly. Constant steps
    β = γ = 0.01 after a burn-in of 300k iterations; ω and η are averaged over the next 400k (batch means of
    20k, longer than the critic's memory of about 1/(β d(s)) iterations, give the standard errors). The centred
    critic must equal the centred TD fixed point and η the exact J, within 4.5 standard errors plus β (the
    O(β) bias of constant-step stochastic approximation; measured here: at most 0.005 at β = 0.01)."""
    mdp = TabularMDP.from_grid(GridSpec.from_text("S..\n.#.\n..G", slip=0.2))
    beta = 0.01
    cfg = LearnerConfig(
        method="vanilla", vanilla_rollout=2, lr_actor=1e-300, lr_critic=beta, lr_reward=beta, features=features
    )
    phi = F.features(mdp, features)
    theta = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions))
    st = S.init_state(mdp, cfg, phi, seed=3)
    st.theta[:] = theta
    work = K.workspace(mdp, cfg, phi)  # the kernel: tested bit for bit equal to the readable learner
    K.run_fast(mdp, cfg, phi, st, 10**12, 300_000, work)  # burn-in
    batches, per, every = 20, 20_000, 50
    om, et = np.empty((batches, phi.shape[1])), np.empty(batches)
    for b in range(batches):
        acc_o, acc_e = np.zeros(phi.shape[1]), 0.0
        for _ in range(per // every):
            K.run_fast(mdp, cfg, phi, st, 10**12, every, work)
            acc_o += st.omega
            acc_e += st.eta
        om[b], et[b] = acc_o / (per // every), acc_e / (per // every)
    np.testing.assert_array_equal(st.theta, theta)  # frozen

    pi = exact.softmax(theta)
    d = exact.stationary_distribution(mdp, pi)
    J = exact.average_reward(mdp, pi)
    reach = mdp.reachable

    def centred(v):  # values on the reachable states minus their d-mean (the constant TD cannot see)
        return (v - d @ v)[reach]

    v_hat = np.array([centred(phi @ w) for w in om])
    v_star = centred(phi @ exact.td_fixed_point(mdp, pi, phi))
    se = v_hat.std(axis=0, ddof=1) / math.sqrt(batches)
    tol = 4.5 * se + beta
    assert np.all(np.abs(v_hat.mean(axis=0) - v_star) < tol), (v_hat.mean(axis=0) - v_star, se)
    assert abs(et.mean() - J) < 4.5 * et.std(ddof=1) / math.sqrt(batches) + beta * J
    assert np.ptp(v_star) > 10 * tol.max()  # a critic stuck at 0 (or any constant) would be seen


# -- rollout lengths: the histogram against the law of N -----------------------------------------------------------
@pytest.mark.parametrize("t_max, mean", [(8, 24 / 7), (16, 64 / 15)], ids=["T8", "T16"])
def test_rollout_histogram_matches_the_law_of_n(t_max, mean):
    """reference-code levels: E[N] = 24/7 for T_max 8 and 64/15 for 16 (the paper's "3.42 / 4.26"), Var[N]
    from `estimators.rollout_length_variance`; each bin is Binomial(n, P(N = 2^j))."""
    mdp = TabularMDP.from_grid(GridSpec.from_text("S..\n...\n..G"))
    cfg = LearnerConfig(t_max=t_max, mlmc_variant="reference-code")
    phi = F.features(mdp, "tabular")
    st = S.init_state(mdp, cfg, phi, seed=t_max)
    n = 200_000
    assert L.run(mdp, cfg, phi, st, 10**12, 1_000) == 1_000  # the readable learner, then the kernel
    assert K.run_fast(mdp, cfg, phi, st, 10**12, n - 1_000) == n - 1_000
    assert E.expected_rollout_length("reference-code", t_max) == pytest.approx(mean, rel=1e-15)
    var = E.rollout_length_variance("reference-code", t_max)
    assert abs(st.samples / n - mean) < 4 * math.sqrt(var / n)
    p = E.level_probabilities("reference-code", t_max)
    counts = st.rollout_counts
    for j, pj in enumerate(p, start=1):
        assert abs(counts[2**j] - n * pj) < 4.5 * math.sqrt(n * pj * (1 - pj)), (j, counts[2**j], n * pj)
    assert counts.sum() == n and counts[[k for k in range(len(counts)) if k & (k - 1) or k < 2]].sum() == 0
    # power: the "paper" law (E[N] = 3.125 / 4.0625) is many standard errors away
    assert abs(E.expected_rollout_length("paper", t_max) - mean) > 10 * math.sqrt(var / n)
