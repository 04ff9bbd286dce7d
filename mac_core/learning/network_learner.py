"""MAC and vanilla actor-critic with the authors' networks (features "mlp"), written to be read next to
Algorithm 1 (docs/design.md §4, §10).

The iteration is `learners.iteration`'s, line for line, with the two linear maps replaced by networks
(`mac_core/model/network.py`): the actor's logits are MLP_θ(x_s), one per action, π_θ(·|s) their softmax,
and the critic is V_ω(s) = MLP_ω(x_s), on the inputs x_s = (row, col, goal row, goal col). θ and ω are the
networks' flat parameter vectors. Line 8's terms become

    δ_i = r_i - η_t + V_ωt(s_{i+1}) - V_ωt(s_i)
    f_i = r_i - η_t,   g_i = δ_i ∇_ω V_ωt(s_i),   h_i = δ_i ∇_θ log π_θt(a_i|s_i)

(semi-gradient TD(0) for the critic, as the linear g_i = δ_i φ(s_i) is), the gradients by backprop
through the networks, combined with the same weights w_i (MLMC, or 1/N). Line 9 is unchanged: η, then
ω ← Π_{‖ω‖≤R_ω}(ω + βg) over all the critic's parameters, θ ← θ + αh, per coordinate for AdaGrad.
θ and ω are fixed during an iteration, so π_θt and V_ωt are computed once per iteration for every state
(`network.forward`) and the rollout reads them. The chain rule is linear in the output gradient, so
Σ_i w_i δ_i ∇_θ log π(a_i|s_i) is computed as one backprop per distinct state s of the rollout, of the summed
output gradients Σ_{i: s_i = s} w_i δ_i (e_{a_i} − π(·|s)) (and Σ w_i δ_i for the critic): `backprop`.

Randomness: the same uniforms in the same pattern as `learners.py` (a start draw where a rollout may start
afresh, one for MAC's level, two per step), from the run's stream. `network_kernel.run_fast` does the same
maths on the same stream, bit for bit (tests/test_network.py): every sum here has a fixed order that the
kernel reproduces (`network.layer`, `backprop`, the softmax of `learners.policy_row`, per-sample sums in
sample order, states in the order the rollout first reaches them).
"""

from __future__ import annotations

import math

import numpy as np

from mac_core.model import network
from mac_core.model.mdp import TabularMDP

from . import learners
from .config import LearnerConfig
from .estimators import cut_mlmc_weights, fixed_weights, mlmc_weights, rollout_length, sample_level
from .learner_state import (
    LearnerState,
    draws_start,
)
from .learners import commit, draw_initial, env_step, policy_row, squared_norm, step_sizes


def backprop(net: list[np.ndarray], grads: list[np.ndarray], x: np.ndarray, z1, z2, go: np.ndarray) -> None:
    """grads += Σ_k go[k] ∂out_k(x)/∂p for one input x (hidden ReLU outputs z1, z2): backprop through the
    network `net` = (W1, b1, W2, b2, W3, b3) into `grads` (the same layout), in the kernel's order: each
    back-propagated sum over a layer's units in ascending order, over the units that are on (relu' = 1)."""
    W1, _, W2, _, W3, _ = net
    G1, g1, G2, g2, G3, g3 = grads
    d2 = np.zeros(W3.shape[0])  # ∂/∂z2 = Σ_b go[b] W3[:, b]
    for b in range(len(go)):
        d2 = d2 + go[b] * W3[:, b]
    g3 += go
    G3 += np.outer(z2, go)
    d1 = np.zeros(W2.shape[0])  # ∂/∂z1 = Σ over the active units i of layer 2 of d2[i] W2[:, i]
    for i in np.flatnonzero(z2 > 0.0):
        g2[i] += d2[i]
        G2[:, i] += z1 * d2[i]
        d1 = d1 + W2[:, i] * d2[i]
    for i in np.flatnonzero(z1 > 0.0):
        g1[i] += d1[i]
        G1[:, i] += x * d1[i]


def iteration(mdp: TabularMDP, cfg: LearnerConfig, X: np.ndarray, state: LearnerState, draw, tables) -> None:
    """One iteration t of Algorithm 1 with the networks on `state` (in place), its uniforms from `draw()`.
    `X` is the networks' inputs (`network.inputs`); `tables` is `(outcome_tables(mdp), initial_tables(mdp))`."""
    theta, omega, eta, t = state.theta, state.omega, state.eta, state.t
    n_a = mdp.n_actions
    out_tables, init = tables
    L = cfg.episode_length
    episode_samples = state.episode_samples

    # π_θt and V_ωt of every state (fixed during the iteration), with both networks' hidden outputs
    logits, (za1, za2) = network.forward(theta, X, n_a)
    values, (zc1, zc2) = network.forward(omega, X, 1)
    V = values[:, 0]
    rows = [policy_row(logits[s]) for s in range(mdp.n_states)]
    pi = np.array([p for p, _ in rows])
    cum_pi = np.array([c for _, c in rows])

    # line 4 (first half): the rollout's first state (as learners.iteration)
    s1 = state.state
    if draws_start(cfg):
        u_start = draw()
        if cfg.rollout_start == "restart" or episode_samples >= L:
            s1 = draw_initial(init, u_start)
            episode_samples = 0

    # line 3: the rollout length and the weights
    if cfg.method == "mac":
        J = sample_level(draw(), cfg.mlmc_variant, cfg.t_max)
        N = rollout_length(J, cfg.t_max)
        w = mlmc_weights(J, cfg.t_max)
    else:
        N = cfg.rollout
        w = fixed_weights(N)

    # lines 4-7: a_i ~ π_θt(·|s_i), (s_{i+1}, r_i) ~ P(·|s_i, a_i); with episodes, cut where the episode ends
    s = np.empty(N + 1, dtype=np.int64)
    a = np.empty(N, dtype=np.int64)
    r = np.empty(N)
    s[0] = s1
    n = N
    for i in range(N):
        a[i] = np.sum(draw() >= cum_pi[s[i], :-1])  # inversion of the cumulative softmax row
        s[i + 1], r[i], done = env_step(mdp, out_tables, s[i], a[i], draw())
        if L > 0:
            episode_samples += 1
            if done or episode_samples >= L:
                n = i + 1
                if done:
                    episode_samples = 0
                break
    if n < N:
        w = cut_mlmc_weights(n) if cfg.method == "mac" else fixed_weights(n)
        N = n

    # line 8: per-sample terms combined with the weights w, as output gradients per state
    f = 0.0
    out_actor: dict[int, np.ndarray] = {}  # s -> Σ_{i: s_i = s} w_i δ_i (e_{a_i} - π(·|s)), first-reached order
    out_critic: dict[int, float] = {}  # s -> Σ_{i: s_i = s} w_i δ_i
    for i in range(N):
        if w[i] == 0.0:  # adds exactly nothing
            continue
        delta = r[i] - eta + V[s[i + 1]] - V[s[i]]  # TD error δ_i
        f += w[i] * (r[i] - eta)  # f_i = r_i - η_t
        cw = w[i] * delta
        grad_log_pi = (np.arange(n_a) == a[i]) - pi[s[i]]  # ∂ log π(a_i|s_i) / ∂ logits
        out_actor[int(s[i])] = out_actor.get(int(s[i]), np.zeros(n_a)) + cw * grad_log_pi
        out_critic[int(s[i])] = out_critic.get(int(s[i]), 0.0) + cw
    # g = Σ_i w_i δ_i ∇_ω V_ω(s_i), h = Σ_i w_i δ_i ∇_θ log π_θ(a_i|s_i): backprop, once per state
    g, h = np.zeros_like(omega), np.zeros_like(theta)
    actor, critic = network.unpack(theta, X.shape[1], n_a), network.unpack(omega, X.shape[1], 1)
    h_parts, g_parts = network.unpack(h, X.shape[1], n_a), network.unpack(g, X.shape[1], 1)
    for q, go in out_actor.items():
        backprop(actor, h_parts, X[q], za1[q], za2[q], go)
        backprop(critic, g_parts, X[q], zc1[q], zc2[q], np.array([out_critic[q]]))

    # step sizes γ_t, β_t, α_t
    h_sq_sum = state.h_sq_sum + squared_norm(h) if cfg.schedule == "theory" else state.h_sq_sum
    gamma, beta, alpha = step_sizes(cfg, t, h_sq_sum)

    # line 9: the updates
    eta_new = eta + gamma * f
    if cfg.adagrad:
        critic_accum = state.critic_accum + g * g
        actor_accum = state.actor_accum + h * h
        omega_new = omega + beta * g / (np.sqrt(critic_accum) + cfg.adagrad_eps)
        theta_new = theta + alpha * h / (np.sqrt(actor_accum) + cfg.adagrad_eps)
    else:
        critic_accum, actor_accum = state.critic_accum, state.actor_accum
        omega_new = omega + beta * g
        theta_new = theta + alpha * h
    norm = math.sqrt(squared_norm(omega_new))
    if norm > cfg.critic_radius:  # Π onto the ball ‖ω‖ <= R_ω (all the critic's parameters)
        omega_new = omega_new * (cfg.critic_radius / norm)

    commit(state, eta_new, omega_new, theta_new, critic_accum, actor_accum, h_sq_sum, s, r, N, episode_samples)


def run(mdp, cfg, X, state, max_samples, max_iters, uniforms=None) -> int:
    """`learners.run`, whose loop runs this file's `iteration` when the features are "mlp"."""
    assert cfg.features == "mlp", cfg.features
    return learners.run(mdp, cfg, X, state, max_samples, max_iters, uniforms)


def explain_divergence(mdp, cfg, X, state) -> str:
    """`learners.explain_divergence`, which replays this file's `iteration` when the features are "mlp"."""
    assert cfg.features == "mlp", cfg.features
    return learners.explain_divergence(mdp, cfg, X, state)


__all__ = ["backprop", "explain_divergence", "iteration", "run"]
