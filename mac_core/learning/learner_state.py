"""What a learner is made of: its features φ, its state (θ, ω, η, the current state, counters, the random
stream) and the sizes its buffers need. Shared by the readable learner (`learners.py`) and the kernel
(`kernels.py`), which reads and updates the same `LearnerState`."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from mac_core.model import network
from mac_core.model.mdp import TabularMDP

from .config import LearnerConfig
from .estimators import max_rollout
from .xoshiro import seed_state

EXPLODE = 1e6
"""|θ|, |ω| or |η| above this stops a run with status `STATUS_EXPLODED`."""
STATUS_OK, STATUS_NONFINITE, STATUS_EXPLODED = 0, 1, 2
STATUS_NAMES = {STATUS_OK: "ok", STATUS_NONFINITE: "non-finite", STATUS_EXPLODED: "exploded"}


# -- sizes -------------------------------------------------------------------------------------------------
def max_rollout_length(cfg: LearnerConfig) -> int:
    """N_max: the longest rollout one iteration may take (2^j_max <= T_max for MAC, the fixed N for vanilla)."""
    return max_rollout(cfg.t_max) if cfg.method == "mac" else cfg.rollout


def draws_start(cfg: LearnerConfig) -> bool:
    """Whether each iteration takes a uniform for a draw of its first state from the initial distribution."""
    return cfg.rollout_start == "restart" or cfg.episode_length > 0


def histogram_size(cfg: LearnerConfig) -> int:
    """Length of `rollout_counts` (index = N): max(T_max, vanilla N) + 1, the same for both methods."""
    return max(cfg.t_max, cfg.rollout) + 1


# -- state -----------------------------------------------------------------------------------------------
@dataclass
class LearnerState:
    """Everything a run needs to continue (JSON-able through `to_dict` / `from_dict`)."""

    theta: np.ndarray
    """Actor: softmax logits θ (S, A); with "mlp" features the actor network's flat parameters (`network.py`)."""
    omega: np.ndarray
    """Critic weights ω (k,), V_ω(s) = φ(s)ᵀω; with "mlp" features the critic network's flat parameters."""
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
    rng: np.ndarray
    """The run's random stream: the xoshiro256+ state, 4 uint64 words (`xoshiro.py`)."""
    t: int = 0
    """Iterations done."""
    samples: int = 0
    """Environment samples (steps) processed."""
    h_sq_sum: float = 0.0
    """Σ_k ‖h_k‖² over the iterations done, which the "theory" actor step size needs (0 under "constant")."""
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
        "rng": np.uint64,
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


def parameter_shapes(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray) -> tuple[tuple, tuple]:
    """The shapes of θ and ω: (S, A) and (k,), or the two networks' flat parameter vectors for "mlp"."""
    if cfg.features == "mlp":
        n_in = phi.shape[1]
        return (network.n_params(n_in, mdp.n_actions),), (network.n_params(n_in, 1),)
    return (mdp.n_states, mdp.n_actions), (phi.shape[1],)


def init_state(
    mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, start_state: int | None = None, seed=0, net_seed: int = 0
) -> LearnerState:
    """θ_0 = 0 (the uniform policy), ω_0 = 0, η_0 = 0, at `start_state` (default: the grid's start), with the
    random stream seeded from `seed` (a `SeedSequence` or its entropy, `xoshiro.seed_state`). With "mlp"
    features θ_0 and ω_0 are the networks' initial parameters drawn from `net_seed` (`network.init_actor`,
    `init_critic`: a Trainer gives the run's seed, so both methods start from the same networks)."""
    s0 = mdp.start_state if start_state is None else int(start_state)
    if not 0 <= s0 < mdp.n_states:
        raise ValueError(f"start_state {s0} is not in 0..{mdp.n_states - 1}")
    n_s = mdp.n_states
    theta_shape, omega_shape = parameter_shapes(mdp, cfg, phi)
    if cfg.features == "mlp":
        theta, omega = network.init_actor(net_seed, mdp.n_actions), network.init_critic(net_seed)
    else:
        theta, omega = np.zeros(theta_shape), np.zeros(omega_shape)
    return LearnerState(
        theta=theta,
        omega=omega,
        eta=0.0,
        state=s0,
        actor_accum=np.zeros(theta_shape),
        critic_accum=np.zeros(omega_shape),
        visits=np.zeros(n_s, dtype=np.int64),
        rollout_counts=np.zeros(histogram_size(cfg), dtype=np.int64),
        last_path=np.zeros(histogram_size(cfg), dtype=np.int64),
        rng=seed_state(seed),
    )


def check_shapes(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray, state: LearnerState) -> None:
    """Raise ValueError if `state` and `phi` do not fit this MDP and config."""
    n_s = mdp.n_states
    if phi.ndim != 2 or phi.shape[0] != n_s:
        raise ValueError(f"phi must have shape (S={n_s}, k), got {phi.shape}")
    if (state.theta.shape, state.omega.shape) != parameter_shapes(mdp, cfg, phi):
        raise ValueError("the learner state does not fit this MDP / these features")
    if len(state.last_path) < max_rollout_length(cfg) + 1 or len(state.rollout_counts) < histogram_size(cfg):
        raise ValueError("the learner state was made for another config (rollout buffers too short)")
    if not 0 <= state.state < n_s:
        raise ValueError(f"current state {state.state} is not in 0..{n_s - 1}")
    if state.rng.dtype != np.uint64 or state.rng.shape != (4,) or not state.rng.any():
        raise ValueError("the learner state's random stream must be 4 uint64 words, not all zero")
