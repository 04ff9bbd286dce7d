"""MAC and vanilla actor-critic, written to be read next to Algorithm 1 of the paper (DESIGN §4).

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

The paper's update (eq. Critic_update_MAC) has typos that are fixed here as DESIGN §4.5 says: the signs of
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

**Randomness is an input**: `run` reads pre-drawn uniforms u[pos], u[pos+1], ... in a fixed pattern: MAC
takes 1 uniform for the level, then 2 per rollout step (the action, by inversion of the cumulative
softmax row; the outcome (next state, reward), by inversion of the cumulative outcome row), always 2 per
step even where the outcome is deterministic. Vanilla AC takes 2 per step. With "restart" or episodes, every iteration first takes 1 uniform for
a draw of s^1_t from the initial distribution (used where the rollout starts afresh). `kernels.run_fast` does the same
maths on the same uniforms and is tested equal to this file; where the order of floating-point operations
matters (softmax, dot products, squared norms) this file fixes it with small helpers (`policy_row`,
`dot`, `squared_norm`) so that the compiled kernel can reproduce it bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from .docs import field_docs
from .estimators import (
    VARIANTS,
    check_t_max,
    check_variant,
    cut_mlmc_weights,
    default_vanilla_rollout,
    fixed_weights,
    max_rollout,
    mlmc_weights,
    rollout_length,
    sample_level,
)
from .mdp import TabularMDP

METHODS = ("mac", "vanilla")
SCHEDULES = ("constant", "theory")
OPTIMIZERS = ("sgd", "adagrad")
FEATURES = ("tabular", "coords")
ROLLOUT_STARTS = ("continue", "restart")
MAX_EPISODE = 1_000_000

EXPLODE = 1e6
"""|θ|, |ω| or |η| above this stops a run with status `STATUS_EXPLODED`."""
STATUS_OK, STATUS_NONFINITE, STATUS_EXPLODED = 0, 1, 2
STATUS_NAMES = {STATUS_OK: "ok", STATUS_NONFINITE: "non-finite", STATUS_EXPLODED: "exploded"}


@dataclass(frozen=True)
class LearnerConfig:
    """Settings of one learner. Defaults: the paper's 6×6 experiment (T_max 8, learning rate 0.01)."""

    method: str = "mac"
    """Gradient estimator: "mac" (MLMC rollouts of random length) or "vanilla" (fixed-length rollouts, plain mean)."""
    t_max: int = 8
    """MAC's maximum rollout length T_max, an integer >= 2 (rollouts are 2^J <= T_max samples; paper: 8 on 6×6, 16 on 10×10)."""
    mlmc_variant: str = "reference-code"
    """Level law: "paper" (drop levels with 2^J > T_max, unbiased for l^j_max) or "reference-code" (redraw them, what the authors ran)."""
    vanilla_rollout: int = 3
    """Vanilla AC's fixed rollout length in samples, >= 1 (paper: 3 for T_max 8, 4 for 16; see `default_vanilla_rollout`)."""
    lr_actor: float = 0.01
    """Actor step size α (base value), > 0 (paper: 0.01 on 6×6, 0.005 on 10×10)."""
    lr_critic: float = 0.01
    """Critic step size β (base value), > 0."""
    lr_reward: float = 0.01
    """Average-reward tracking step size γ (base value), > 0."""
    schedule: str = "constant"
    """Step sizes: "constant" (the paper's experiments) or "theory": γ_t = lr_reward(1+t)^-ν, β_t = lr_critic(1+t)^-ν, α_t = lr_actor(1+t)^-σ / sqrt(Σ_k≤t ‖h_k‖²)."""
    optimizer: str = "sgd"
    """"sgd" (plain steps) or "adagrad" (per-coordinate AdaGrad on actor and critic, as the authors' code did for MAC; η stays plain)."""
    features: str = "tabular"
    """Critic features φ(s): "tabular" (one-hot, k = S) or "coords" ((row, col, 1)/√3 scaled to [0, 1], k = 3)."""
    critic_radius: float = 100.0
    """Projection radius R_ω of the critic, ‖ω‖ <= R_ω, > 0. ‖ω*‖ is about 1.3 on paper-6x6 and 2.2 on paper-10x10, so 100 never binds there."""
    nu: float = 0.5
    """Exponent ν of the "theory" schedule for γ_t and β_t, in (0, 1)."""
    sigma: float = 0.75
    """Exponent σ of the "theory" schedule for α_t, in (0, 1), σ > ν for two timescales."""
    adagrad_eps: float = 1e-10
    """AdaGrad's ε in step/(sqrt(Σ grad²) + ε), > 0 (torch's default)."""
    rollout_start: str = "continue"
    """Where a rollout starts: "continue" (where the last one ended: the paper) or "restart" (every rollout from the initial distribution)."""
    episode_length: int = 0
    """Episodes: 0 = none (the paper); L > 0: an episode ends at the goal or after L samples, a rollout is cut where its episode ends, and a timed-out episode restarts from the initial distribution (the authors' code: 200)."""

    def __post_init__(self):
        def choice(name, options):
            if getattr(self, name) not in options:
                raise ValueError(f"{name} must be one of {', '.join(options)}, got {getattr(self, name)!r}")

        choice("method", METHODS)
        choice("schedule", SCHEDULES)
        choice("optimizer", OPTIMIZERS)
        choice("features", FEATURES)
        choice("rollout_start", ROLLOUT_STARTS)
        L = self.episode_length
        if isinstance(L, bool) or not isinstance(L, (int, np.integer)) or not 0 <= L <= MAX_EPISODE:
            raise ValueError(f"episode_length must be an integer in 0..{MAX_EPISODE:,}, got {L!r}")
        check_variant(self.mlmc_variant)
        check_t_max(self.t_max)
        v = self.vanilla_rollout
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"vanilla_rollout must be an integer >= 1, got {v!r}")
        for name in ("lr_actor", "lr_critic", "lr_reward", "critic_radius", "adagrad_eps"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (x > 0 and math.isfinite(x)):
                raise ValueError(f"{name} must be a finite number > 0, got {x!r}")
        for name in ("nu", "sigma"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not (0 < x < 1):
                raise ValueError(f"{name} must be in (0, 1), got {x!r}")

    @classmethod
    def paper(cls, grid: str = "paper-6x6", **kw) -> LearnerConfig:
        """The paper's settings for its two grids (T_max, learning rate, vanilla rollout)."""
        t_max, lr = {"paper-6x6": (8, 0.01), "paper-10x10": (16, 0.005)}[grid]
        base = dict(
            t_max=t_max, vanilla_rollout=default_vanilla_rollout(t_max), lr_actor=lr, lr_critic=lr, lr_reward=lr
        )
        base.update(kw)
        return cls(**base)


def field_help(cls=LearnerConfig) -> dict[str, str]:
    """{field name: its docstring line} (for the UI's help texts and the CLI's --help)."""
    return field_docs(cls)


def max_rollout_length(cfg: LearnerConfig) -> int:
    """N_max: the longest rollout one iteration may take (2^j_max <= T_max for MAC, the fixed N for vanilla)."""
    return max_rollout(cfg.t_max) if cfg.method == "mac" else cfg.vanilla_rollout


def draws_start(cfg: LearnerConfig) -> bool:
    """Whether each iteration takes a uniform for a draw of its first state from the initial distribution."""
    return cfg.rollout_start == "restart" or cfg.episode_length > 0


def uniforms_needed(cfg: LearnerConfig) -> int:
    """The most uniforms one iteration may consume: (1 for the start if it may restart) + (1 for the level if
    MAC) + 2 per step × N_max."""
    return int(draws_start(cfg)) + (1 if cfg.method == "mac" else 0) + 2 * max_rollout_length(cfg)


def histogram_size(cfg: LearnerConfig) -> int:
    """Length of `rollout_counts` (index = N): max(T_max, vanilla_rollout) + 1, the same for both methods."""
    return max(cfg.t_max, cfg.vanilla_rollout) + 1


# -- features --------------------------------------------------------------------------------------------
def features(mdp: TabularMDP, kind: str) -> np.ndarray:
    """Φ (S, k) with ‖φ(s)‖ <= 1 (the paper's assumption): "tabular" one-hot (k = S), or "coords":
    (row/(rows-1), col/(cols-1), 1)/√3 (k = 3; a coordinate of a 1-wide grid is 0)."""
    if kind == "tabular":
        return np.eye(mdp.n_states)
    if kind == "coords":
        if mdp.coords is None or mdp.shape is None:
            raise ValueError(
                f"'coords' features need a grid MDP with cell coordinates; {mdp.name or 'this MDP'} has none: use 'tabular'"
            )
        n_r, n_c = mdp.shape
        rc = mdp.coords.astype(np.float64)
        row = rc[:, 0] / (n_r - 1) if n_r > 1 else np.zeros(len(rc))
        col = rc[:, 1] / (n_c - 1) if n_c > 1 else np.zeros(len(rc))
        return np.stack([row, col, np.ones(len(rc))], axis=1) / math.sqrt(3.0)
    raise ValueError(f"unknown features {kind!r}; choose one of {', '.join(FEATURES)}")


# -- state -----------------------------------------------------------------------------------------------
@dataclass
class LearnerState:
    """Everything a run needs to continue (JSON-able through `to_dict` / `from_dict`)."""

    theta: np.ndarray
    """Actor: softmax logits θ (S, A)."""
    omega: np.ndarray
    """Critic weights ω (k,), V_ω(s) = φ(s)ᵀω."""
    eta: float
    """Average-reward estimate η."""
    state: int
    """The current state s^1_t (where the next rollout starts)."""
    actor_accum: np.ndarray
    """AdaGrad accumulator Σ h² of the actor (S, A) (zeros under SGD)."""
    critic_accum: np.ndarray
    """AdaGrad accumulator Σ g² of the critic (k,) (zeros under SGD)."""
    visits: np.ndarray
    """State visit counts (S,), int64: the states s_1..s_N where actions were taken."""
    rollout_counts: np.ndarray
    """Histogram of the rollout length N per iteration (index = N), int64."""
    last_path: np.ndarray
    """States of the last rollout s_1..s_{N+1} (first `last_path_len` entries), int64, length `histogram_size(cfg)`."""
    t: int = 0
    """Iterations done."""
    samples: int = 0
    """Environment samples (steps) processed."""
    h_sq_sum: float = 0.0
    """Σ_k ‖h_k‖² over the iterations done (the "theory" actor step size)."""
    reward_sum: float = 0.0
    """Total reward received (running mean reward = reward_sum / samples)."""
    last_path_len: int = 0
    """Number of valid entries of `last_path` (N + 1, or 0 before the first iteration)."""
    episode_samples: int = 0
    """Samples taken in the current episode (with `episode_length` > 0; reaching it starts a new episode)."""
    status: int = STATUS_OK
    """0 ok, 1 non-finite, 2 exploded (|θ|, |ω| or |η| > 1e6): the run stopped; the state is the last good one."""
    extra: dict = field(default_factory=dict)
    """Free-form JSON-able annotations (not used by the algorithm)."""

    _ARRAYS = {
        "theta": np.float64,
        "omega": np.float64,
        "actor_accum": np.float64,
        "critic_accum": np.float64,
        "visits": np.int64,
        "rollout_counts": np.int64,
        "last_path": np.int64,
    }

    @property
    def mean_reward(self) -> float:
        return self.reward_sum / self.samples if self.samples else 0.0

    def copy(self) -> LearnerState:
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        for k in self._ARRAYS:
            kw[k] = kw[k].copy()
        kw["extra"] = dict(self.extra)
        return LearnerState(**kw)

    def to_dict(self) -> dict:
        d = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, (np.floating, float)):
                v = float(v)
            elif isinstance(v, (np.integer, int)):
                v = int(v)
            d[f.name] = v
        return d

    @classmethod
    def from_dict(cls, d: dict) -> LearnerState:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown learner-state field(s): {', '.join(unknown)}")
        kw = dict(d)
        for k, dtype in cls._ARRAYS.items():
            kw[k] = np.array(kw[k], dtype=dtype)
        kw["eta"] = float(kw["eta"])
        kw["h_sq_sum"] = float(kw.get("h_sq_sum", 0.0))
        kw["reward_sum"] = float(kw.get("reward_sum", 0.0))
        for k in ("state", "t", "samples", "last_path_len", "status", "episode_samples"):
            if k in kw:
                kw[k] = int(kw[k])
        kw["extra"] = dict(kw.get("extra", {}))
        return cls(**kw)


def init_state(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, start_state: int | None = None) -> LearnerState:
    """θ_0 = 0 (the uniform policy), ω_0 = 0, η_0 = 0, at `start_state` (default: the grid's start)."""
    s0 = mdp.start_state if start_state is None else int(start_state)
    if not 0 <= s0 < mdp.n_states:
        raise ValueError(f"start_state {s0} is not in 0..{mdp.n_states - 1}")
    n_s, n_a, k = mdp.n_states, mdp.n_actions, phi.shape[1]
    return LearnerState(
        theta=np.zeros((n_s, n_a)),
        omega=np.zeros(k),
        eta=0.0,
        state=s0,
        actor_accum=np.zeros((n_s, n_a)),
        critic_accum=np.zeros(k),
        visits=np.zeros(n_s, dtype=np.int64),
        rollout_counts=np.zeros(histogram_size(cfg), dtype=np.int64),
        last_path=np.zeros(histogram_size(cfg), dtype=np.int64),
    )


# -- small helpers that fix the floating-point order --------------------------------------------------------
def policy_row(theta_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """π_θ(·|s) and its cumulative sums, from the logits θ[s] (math.exp and left-to-right sums, as the kernel)."""
    m = max(theta_s)
    e = np.array([math.exp(x - m) for x in theta_s])
    pi = e / np.cumsum(e)[-1]
    return pi, np.cumsum(pi)


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """Σ_k x_k y_k summed left to right."""
    return float(np.cumsum(x * y)[-1])


def squared_norm(x: np.ndarray) -> float:
    """‖x‖² summed left to right over the flattened array."""
    x = np.ravel(x)
    return float(np.cumsum(x * x)[-1])


def outcome_tables(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """(cumulative out_prob (S, A, K), n_out (S, A)): what the outcome draw inverts.

    n_out is 1 + the index of the last outcome with positive probability, so padding (probability 0) is
    never drawn even when rounding leaves the cumulative sum a hair below 1."""
    positive = mdp.out_prob > 0
    k = mdp.out_prob.shape[2]
    n_out = k - np.argmax(positive[:, :, ::-1], axis=2)
    return np.cumsum(mdp.out_prob, axis=2), n_out.astype(np.int64)


def env_step(mdp: TabularMDP, tables, s: int, a: int, u: float) -> tuple[int, float, bool]:
    """(s', r, episode ends) ~ the joint outcome law of (s, a), by inversion of its cumulative row with one uniform."""
    cum_out, n_out = tables
    k = int(np.sum(u >= cum_out[s, a, : n_out[s, a] - 1]))
    return int(mdp.out_next[s, a, k]), float(mdp.out_reward[s, a, k]), bool(mdp.out_done[s, a, k])


def initial_tables(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """(the states with positive initial probability, their cumulative probabilities): what a start draw inverts."""
    support = np.flatnonzero(mdp.initial > 0).astype(np.int64)
    return support, np.cumsum(mdp.initial[support])


def draw_initial(init, u: float) -> int:
    """s ~ the initial distribution, by inversion with one uniform (no comparison at all for a single start)."""
    support, cum = init
    return int(support[np.sum(u >= cum[:-1])])


def step_sizes(cfg: LearnerConfig, t: int, h_sq_sum: float) -> tuple[float, float, float]:
    """(γ_t, β_t, α_t). "theory": α_t = lr_actor (1+t)^-σ / sqrt(Σ_k≤t ‖h_k‖²), 0 while that sum is 0."""
    if cfg.schedule == "constant":
        return cfg.lr_reward, cfg.lr_critic, cfg.lr_actor
    gamma = cfg.lr_reward * (1.0 + t) ** -cfg.nu
    beta = cfg.lr_critic * (1.0 + t) ** -cfg.nu
    alpha = cfg.lr_actor * (1.0 + t) ** -cfg.sigma / math.sqrt(h_sq_sum) if h_sq_sum > 0.0 else 0.0
    return gamma, beta, alpha


# -- Algorithm 1 -------------------------------------------------------------------------------------------
def iteration(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, state: LearnerState, u, pos: int, tables) -> int:
    """One iteration t of Algorithm 1 on `state` (in place); returns the new position in `u`.

    `tables` is `(outcome_tables(mdp), initial_tables(mdp))`."""
    theta, omega, eta, t = state.theta, state.omega, state.eta, state.t
    out_tables, init = tables
    pos0 = pos
    L = cfg.episode_length
    episode_samples = state.episode_samples

    # line 4 (first half): the rollout's first state s^1_t: where the last one ended ("continue"), or a draw
    # from the initial distribution ("restart", or a new episode after a time-out)
    s1 = state.state
    if draws_start(cfg):
        if cfg.rollout_start == "restart" or episode_samples >= L:
            s1 = draw_initial(init, u[pos])
            episode_samples = 0
        pos += 1

    # line 3: the rollout length. MAC: level J_t ~ Geom(1/2), N = 2^J_t (or 1), MLMC weights; vanilla: fixed N, 1/N
    if cfg.method == "mac":
        J = sample_level(u[pos], cfg.mlmc_variant, cfg.t_max)
        pos += 1
        N = rollout_length(J, cfg.t_max)
        w = mlmc_weights(J, cfg.t_max)  # l^0 + 2^J (l^J - l^{J-1}) = Σ_i w_i l_i
    else:
        N = cfg.vanilla_rollout
        w = fixed_weights(N)

    # lines 4-7: a_i ~ π_θt(·|s_i), (s_{i+1}, r_i) ~ P(·|s_i, a_i); with episodes, cut where the episode ends
    s = np.empty(N + 1, dtype=np.int64)
    a = np.empty(N, dtype=np.int64)
    r = np.empty(N)
    s[0] = s1
    n = N
    for i in range(N):
        _, cum_pi = policy_row(theta[s[i]])
        a[i] = np.sum(u[pos] >= cum_pi[:-1])  # inversion of the cumulative softmax row
        s[i + 1], r[i], done = env_step(mdp, out_tables, s[i], a[i], u[pos + 1])
        pos += 2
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

    # step sizes γ_t, β_t, α_t
    h_sq_sum = state.h_sq_sum + squared_norm(h)
    gamma, beta, alpha = step_sizes(cfg, t, h_sq_sum)

    # line 9: the updates (DESIGN §4.5: signs and the actor's step fixed)
    eta_new = eta + gamma * f  # η ← η + γ_t f
    if cfg.optimizer == "adagrad":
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

    # a diverged step is not taken: the state and the position stay as they were, and say what broke
    if not (math.isfinite(eta_new) and np.isfinite(omega_new).all() and np.isfinite(theta_new).all()):
        state.status = STATUS_NONFINITE
        state.extra["diverged"] = diverged_parts(eta_new, omega_new, theta_new)
        return pos0
    if max(abs(eta_new), np.abs(omega_new).max(), np.abs(theta_new).max()) > EXPLODE:
        state.status = STATUS_EXPLODED
        state.extra["diverged"] = diverged_parts(eta_new, omega_new, theta_new)
        return pos0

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
    return pos


def diverged_parts(eta, omega, theta) -> list[str]:
    """Which of "eta", "omega", "theta" is non-finite or above EXPLODE (the names a rejected step records)."""
    return [
        name
        for name, x in (("eta", np.asarray(eta)), ("omega", omega), ("theta", theta))
        if not (np.isfinite(x).all() and np.abs(x).max() <= EXPLODE)
    ]


def run(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    u: np.ndarray,
    pos: int,
    max_samples: int,
    max_iters: int,
) -> int:
    """Iterate in place while state.samples < max_samples, fewer than max_iters iterations were done in this
    call, at least `uniforms_needed(cfg)` uniforms remain in u[pos:], and state.status == 0. Returns the new pos.

    An iteration is atomic (it may overshoot max_samples by less than N).
    """
    _check_shapes(mdp, cfg, phi, state)
    tables = (outcome_tables(mdp), initial_tables(mdp))
    need = uniforms_needed(cfg)
    done = 0
    while state.samples < max_samples and done < max_iters and len(u) - pos >= need and state.status == STATUS_OK:
        pos = iteration(mdp, cfg, phi, state, u, pos, tables)
        done += 1
    return pos


def _check_shapes(mdp, cfg, phi, state):
    n_s, n_a = mdp.n_states, mdp.n_actions
    if phi.ndim != 2 or phi.shape[0] != n_s:
        raise ValueError(f"phi must have shape (S={n_s}, k), got {phi.shape}")
    if state.theta.shape != (n_s, n_a) or state.omega.shape != (phi.shape[1],):
        raise ValueError("the learner state does not fit this MDP / these features")
    if len(state.last_path) < max_rollout_length(cfg) + 1 or len(state.rollout_counts) < histogram_size(cfg):
        raise ValueError("the learner state was made for another config (rollout buffers too short)")
    if not 0 <= state.state < n_s:
        raise ValueError(f"current state {state.state} is not in 0..{n_s - 1}")


__all__ = [
    "FEATURES",
    "LearnerConfig",
    "LearnerState",
    "METHODS",
    "OPTIMIZERS",
    "ROLLOUT_STARTS",
    "SCHEDULES",
    "VARIANTS",
    "features",
    "field_help",
    "init_state",
    "iteration",
    "max_rollout_length",
    "run",
    "uniforms_needed",
]
