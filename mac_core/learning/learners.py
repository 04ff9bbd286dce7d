"""MAC and vanilla actor-critic, written to be read next to Algorithm 1 of the paper (docs/design.md §4).

One iteration t (`iteration`), with θ_t (softmax logits, S×A), ω_t (linear critic, V_ω(s) = φ(s)ᵀω) and
η_t (average-reward estimate):

    line 3     J_t ~ Geom(1/2)  (MAC; see `estimators` for the two variants)     N = 2^J_t  (or 1)
    lines 4-7  roll out N steps with π_θt from the current state s^1_t
    line 8     per-sample terms, eqs. (mlmc_2)-(mlmc_4), with
                   δ_i = r_i - η_t + φ(s_{i+1})ᵀω_t - φ(s_i)ᵀω_t
                   f_i = r_i - η_t,   g_i = δ_i φ(s_i),   h_i = δ_i ∇_θ log π_θt(a_i|s_i)
               combined as l = Σ_i w_i l_i: MLMC weights (eq. MLMC_Gradient) or 1/N (vanilla AC)
    line 9     η_{t+1} = η_t + γ_t f                       (reward tracking)
               ω_{t+1} = Π_{‖ω‖≤R_ω}(ω_t + β_t g)          (critic: TD(0))
               θ_{t+1} = θ_t + α_t h                       (actor)

The paper's update (eq. Critic_update_MAC) has typos that are fixed here as docs/design.md §4.5 says: the signs of
the reward-tracking and critic steps (f = r - η is an ascent direction for η, TD(0) moves ω *along* δφ),
and the actor steps with α_t times h (h already contains δ), not η_t δ h.

Where a rollout starts (line 4) and where it may be cut are the only differences between three
formulations (`rollout_start`, `episode_length`):
- "continue", no episodes (the paper): the next iteration starts where this one ended, s^1_{t+1} = s^{N+1}_t;
- "continue" with episodes of L samples (the authors' code, L = 200): an episode ends on reaching the goal
  (or a trap) or after L samples; a rollout is cut where its episode ends (the MLMC estimate then combines
  the n < N samples it has, `estimators.cut_mlmc_weights`; vanilla averages them) and after a time-out
  the next rollout starts from the initial distribution;
- "restart": every rollout starts from the initial distribution (a simulator that can only be reset).

**Randomness is an input**: an iteration draws uniforms one at a time from `draw()` in a fixed pattern:
with "restart" or episodes, first 1 for a draw of s^1_t from the initial distribution (used where the
rollout starts afresh); MAC then takes 1 for the level; then 2 per rollout step (the action, by inversion
of the cumulative softmax row; the outcome (next state, reward), by inversion of the cumulative outcome
row), always 2 per step even where the outcome is deterministic. `run` draws them from the run's own
stream (xoshiro256+, `xoshiro.py`, its state in `LearnerState.rng`) or from given numbers (worked
examples). `kernels.run_fast` does the same maths on the same stream and is tested equal to this file;
where the order of floating-point operations matters (softmax, dot products, squared norms) this file
fixes it with small helpers (`policy_row`, `dot`, `squared_norm`) so that the compiled kernel can
reproduce it bit for bit. The state types and sizes are in `state.py`, the settings in `config.py`.
"""

from __future__ import annotations

import math

import numpy as np

from mac_core.model.mdp import TabularMDP, initial_tables, outcome_tables

from .config import LearnerConfig
from .estimators import cut_mlmc_weights, fixed_weights, mlmc_weights, rollout_length, sample_level
from .learner_state import (
    EXPLODE,
    STATUS_EXPLODED,
    STATUS_NONFINITE,
    STATUS_OK,
    LearnerState,
    check_shapes,
    draws_start,
)
from .xoshiro import Xoshiro256Plus


# -- small helpers that fix the floating-point order --------------------------------------------------------
def policy_row(theta_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """π_θ(·|s) and its cumulative sums, from the logits θ[s] (math.exp and left-to-right sums, as the kernel)."""
    m = max(theta_s)
    e = np.array([math.exp(x - m) for x in theta_s])
    pi = e * (1.0 / np.cumsum(e)[-1])  # one division, then products (as the kernel)
    return pi, np.cumsum(pi)


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """Σ_k x_k y_k summed left to right."""
    return float(np.cumsum(x * y)[-1])


def squared_norm(x: np.ndarray) -> float:
    """‖x‖² summed left to right over the flattened array."""
    x = np.ravel(x)
    return float(np.cumsum(x * x)[-1])


def env_step(mdp: TabularMDP, tables, s: int, a: int, u: float) -> tuple[int, float, bool]:
    """(s', r, episode ends) ~ the joint outcome law of (s, a), by inversion of its cumulative row with one uniform."""
    cum_out, n_out = tables
    k = int(np.sum(u >= cum_out[s, a, : n_out[s, a] - 1]))
    return int(mdp.out_next[s, a, k]), float(mdp.out_reward[s, a, k]), bool(mdp.out_done[s, a, k])


def draw_initial(init, u: float) -> int:
    """s ~ the initial distribution, by inversion with one uniform (no comparison at all for a single start)."""
    support, cum = init
    return int(support[np.sum(u >= cum[:-1])])


def step_sizes(cfg: LearnerConfig, t: int, h_sq_sum: float) -> tuple[float, float, float]:
    """(γ_t, β_t, α_t). "theory": α_t = α (1+t)^-σ / sqrt(Σ_k≤t ‖h_k‖²), 0 while that sum is 0."""
    lr_actor, lr_critic, lr_reward = cfg.step_sizes
    if cfg.schedule == "constant":
        return lr_reward, lr_critic, lr_actor
    gamma = lr_reward * (1.0 + t) ** -cfg.nu
    beta = lr_critic * (1.0 + t) ** -cfg.nu
    alpha = lr_actor * (1.0 + t) ** -cfg.sigma / math.sqrt(h_sq_sum) if h_sq_sum > 0.0 else 0.0
    return gamma, beta, alpha


# -- Algorithm 1 -------------------------------------------------------------------------------------------
def iteration(
    mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, state: LearnerState, draw, tables, trace: dict | None = None
) -> None:
    """One iteration t of Algorithm 1 on `state` (in place), its uniforms from `draw()`.

    `tables` is `(outcome_tables(mdp), initial_tables(mdp))`. A dict given as `trace` receives this
    function's local variables before the divergence check (J, N, s, a, r, w, f, g, h, γ, β, α, the new η,
    ω, θ, ...): `trace.py` reads them to explain one Step."""
    theta, omega, eta, t = state.theta, state.omega, state.eta, state.t
    out_tables, init = tables
    L = cfg.episode_length
    episode_samples = state.episode_samples

    # line 4 (first half): the rollout's first state s^1_t: where the last one ended ("continue"), or a draw
    # from the initial distribution ("restart", or a new episode after a time-out)
    s1 = state.state
    if draws_start(cfg):
        u_start = draw()
        if cfg.rollout_start == "restart" or episode_samples >= L:
            s1 = draw_initial(init, u_start)
            episode_samples = 0

    # line 3: the rollout length. MAC: level J_t ~ Geom(1/2), N = 2^J_t (or 1), MLMC weights; vanilla: fixed N, 1/N
    if cfg.method == "mac":
        J = sample_level(draw(), cfg.mlmc_variant, cfg.t_max)
        N = rollout_length(J, cfg.t_max)
        w = mlmc_weights(J, cfg.t_max)  # l^0 + 2^J (l^J - l^{J-1}) = Σ_i w_i l_i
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
        _, cum_pi = policy_row(theta[s[i]])
        a[i] = np.sum(draw() >= cum_pi[:-1])  # inversion of the cumulative softmax row
        s[i + 1], r[i], done = env_step(mdp, out_tables, s[i], a[i], draw())
        if L > 0:
            episode_samples += 1
            if done or episode_samples >= L:  # the episode ends here, and so does this rollout
                n = i + 1
                if done:
                    episode_samples = 0  # the goal (or a trap) already sent the chain to the initial law
                break
    if n < N:
        w = cut_mlmc_weights(n) if cfg.method == "mac" else fixed_weights(n)
        N = n

    # line 8: per-sample terms (eqs. mlmc_2 - mlmc_4), combined with the weights w
    f = 0.0
    g = np.zeros_like(omega)
    h = np.zeros_like(theta)
    for i in range(N):
        delta = r[i] - eta + dot(phi[s[i + 1]], omega) - dot(phi[s[i]], omega)  # TD error δ_i
        f += w[i] * (r[i] - eta)  # f_i = r_i - η_t
        g += (w[i] * delta) * phi[s[i]]  # g_i = δ_i φ(s_i)
        pi_s, _ = policy_row(theta[s[i]])
        grad_log_pi = -pi_s  # ∇_θ[s_i] log π(a_i|s_i) = e_{a_i} - π(·|s_i); other rows 0
        grad_log_pi[a[i]] += 1.0
        h[s[i]] += (w[i] * delta) * grad_log_pi  # h_i = δ_i ∇ log π

    # step sizes γ_t, β_t, α_t (the "theory" actor step is normalised by Σ_k<=t ‖h_k‖², kept only there)
    h_sq_sum = state.h_sq_sum + squared_norm(h) if cfg.schedule == "theory" else state.h_sq_sum
    gamma, beta, alpha = step_sizes(cfg, t, h_sq_sum)

    # line 9: the updates (docs/design.md §4.5: signs and the actor's step fixed)
    eta_new = eta + gamma * f  # η ← η + γ_t f
    if cfg.adagrad:
        critic_accum = state.critic_accum + g * g
        actor_accum = state.actor_accum + h * h
        omega_new = omega + beta * g / (np.sqrt(critic_accum) + cfg.adagrad_eps)
        theta_new = theta + alpha * h / (np.sqrt(actor_accum) + cfg.adagrad_eps)
    else:
        critic_accum, actor_accum = state.critic_accum, state.actor_accum
        omega_new = omega + beta * g  # ω ← ω + β_t g ...
        theta_new = theta + alpha * h  # θ ← θ + α_t h
    norm = math.sqrt(squared_norm(omega_new))
    if norm > cfg.critic_radius:  # ... then Π onto the ball ‖ω‖ <= R_ω
        omega_new = omega_new * (cfg.critic_radius / norm)
    if trace is not None:  # what this iteration computed, by the names above (`trace.py` explains a Step)
        trace.update(locals())

    commit(state, eta_new, omega_new, theta_new, critic_accum, actor_accum, h_sq_sum, s, r, N, episode_samples)


def commit(state: LearnerState, eta_new, omega_new, theta_new, critic_accum, actor_accum, h_sq_sum, s, r, N: int,
           episode_samples: int) -> None:  # fmt: skip
    """Line 9's step taken on `state`, and the iteration's bookkeeping (any learner's: tabular, linear or the
    networks). A diverged step is not taken: the state stays as it was, and says what broke."""
    if not (math.isfinite(eta_new) and np.isfinite(omega_new).all() and np.isfinite(theta_new).all()):
        state.status = STATUS_NONFINITE
        state.extra["diverged"] = diverged_parts(eta_new, omega_new, theta_new)
        return
    if max(abs(eta_new), np.abs(omega_new).max(), np.abs(theta_new).max()) > EXPLODE:
        state.status = STATUS_EXPLODED
        state.extra["diverged"] = diverged_parts(eta_new, omega_new, theta_new)
        return

    state.eta = float(eta_new)
    state.omega[:] = omega_new
    state.theta[:] = theta_new
    state.critic_accum[:] = critic_accum
    state.actor_accum[:] = actor_accum
    state.h_sq_sum = h_sq_sum
    # bookkeeping: the next rollout starts where this one ended
    state.state = int(s[N])
    state.episode_samples = episode_samples
    state.t += 1
    state.samples += N
    np.add.at(state.visits, s[:N], 1)
    state.rollout_counts[N] += 1
    for r_i in r[:N]:
        state.reward_sum += r_i
    state.reward_sum = float(state.reward_sum)
    state.last_path[: N + 1] = s[: N + 1]
    state.last_path_len = N + 1


def diverged_parts(eta, omega, theta) -> list[str]:
    """Which of "eta", "omega", "theta" is non-finite or above EXPLODE (the names a rejected step records)."""
    return [
        name
        for name, x in (("eta", np.asarray(eta)), ("omega", omega), ("theta", theta))
        if not (np.isfinite(x).all() and np.abs(x).max() <= EXPLODE)
    ]


PARTS = {
    "eta": ("reward tracker η", "η", "reward-tracker step size γ", "lr_reward"),
    "omega": ("critic ω", "ω", "critic step size β", "lr_critic"),
    "theta": ("actor θ", "θ", "actor step size α", "lr_actor"),
}
"""What `diverged_parts` names: (the part, its symbol, the step size that drives it, its setting)."""


def _iteration_of(cfg: LearnerConfig):
    """The iteration of Algorithm 1 for the config's features: the networks' for "mlp", else this file's."""
    if cfg.features == "mlp":
        from .network_learner import iteration as network_iteration  # (it reuses this file's helpers)

        return network_iteration
    return iteration


def explain_divergence(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, state: LearnerState) -> str:
    """'the critic ω diverged at sample N: …' for a state whose last iteration was rejected (status ≠ 0).

    The compiled learner keeps the last good state and the stream where the rejected iteration began;
    replaying that iteration here names the parts that broke and the step sizes that drive them."""
    probe = state.copy()
    probe.status = 0
    tables = (outcome_tables(mdp), initial_tables(mdp))
    _iteration_of(cfg)(mdp, cfg, phi, probe, Xoshiro256Plus(probe.rng).random, tables)
    parts = probe.extra.get("diverged", []) if probe.status != 0 else []
    what = "non-finite" if state.status == STATUS_NONFINITE else f"above {EXPLODE:,.0f}"
    if not parts:
        return f"diverged at sample {state.samples:,}: |θ|, |ω| or |η| would be {what}; smaller step sizes keep them bounded"
    names = " and the ".join(PARTS[p][0] for p in parts)
    fixes = ", ".join(f"{PARTS[p][2]} ({PARTS[p][3]})" for p in parts)
    symbols = " and ".join(f"|{PARTS[p][1]}|" for p in parts)
    return (
        f"the {names} diverged at sample {state.samples:,}: the next step would make {symbols} {what}. "
        f"The run stopped there with its last good state; a smaller {fixes} keeps it bounded"
    )


def run(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    max_samples: int,
    max_iters: int,
    uniforms=None,
) -> int:
    """Iterate in place while state.samples < max_samples, fewer than max_iters iterations were done in this
    call and state.status == 0; returns the number of iterations done. An iteration is atomic (it may
    overshoot max_samples by less than N).

    The uniforms come from the run's stream `state.rng` (advanced), or, if given, from the iterable
    `uniforms` (then `state.rng` is left alone; the run stops early, between iterations, if they run out).
    A rejected (diverged) iteration leaves the state, and the stream, as they were before it.
    With features "mlp" (the authors' networks) each iteration is `network_learner.iteration`.
    """
    step = _iteration_of(cfg)
    check_shapes(mdp, cfg, phi, state)
    tables = (outcome_tables(mdp), initial_tables(mdp))
    if uniforms is None:
        draw = Xoshiro256Plus(state.rng).random
    else:
        it = iter(uniforms)
        draw = it.__next__
    t0 = state.t
    while state.samples < max_samples and state.t - t0 < max_iters and state.status == STATUS_OK:
        backup = state.copy() if uniforms is not None else None
        stream = state.rng.copy()
        try:
            step(mdp, cfg, phi, state, draw, tables)
        except StopIteration:  # the given numbers ran out mid-iteration: undo it
            state.__dict__.update(backup.__dict__)
            break
        if state.status != STATUS_OK:  # a rejected iteration leaves the stream where it began, to replay it
            state.rng[:] = stream
    return state.t - t0


__all__ = [
    "diverged_parts",
    "draw_initial",
    "explain_divergence",
    "env_step",
    "iteration",
    "policy_row",
    "run",
    "step_sizes",
]
