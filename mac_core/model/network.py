"""The authors' two-layer ReLU network (features "mlp"): its inputs, its parameters, forward and backprop.

The authors' code (`models.py`, `ac_agents.py` of Bridge00/mixing_rate_reinforcement_learning) makes the actor
and the critic fully connected networks with two hidden layers of 64 ReLU units:

    out(x) = W3 relu(W2 relu(W1 x + b1) + b2) + b3

on a state's input x_s = (row, col, goal row, goal col), the cell's coordinates and the goal's as plain
numbers (their `get_state`). The actor's outputs are the logits of π(·|s) (one per action), the critic's
one output is V(s). Initialisation, as theirs: the actor's weights ~ N(0, 0.001²) and its biases, like every
parameter of the critic (`two_layer_net`, torch's default), ~ U(-1/√fan_in, 1/√fan_in).

A network's parameters are one flat vector, in the order W1 (n_in, H1), b1, W2 (H1, H2), b2, W3 (H2, n_out),
b3, each matrix row-major with row k holding input k's weights to every unit of the next layer (torch's
`nn.Linear` weight transposed): a layer is b + Σ_k z_k W[k], a sum of contiguous rows, which the compiled
learner vectorises. `layer` fixes that sum's order (k ascending), so the readable learner and the kernel
give the same bits. θ and ω of a learner with these features are such flat vectors, updated coordinate by
coordinate like the tabular ones. `forward(p, X)` gives the outputs for all rows of X, and
`backward(p, X, cache, G)` gives Σ_b Σ_k G[b, k] ∂out_k(x_b)/∂p, the vector-Jacobian product of backprop.
"""

from __future__ import annotations

import numpy as np

from .mdp import TabularMDP

HIDDEN = (64, 64)
"""The hidden layers' widths (the authors': 64 and 64)."""
INIT_STD = 0.001
"""The standard deviation of the actor's initial weights (the authors' `init_std`)."""
N_INPUTS = 4
"""x_s = (row, col, goal row, goal col)."""


def inputs(mdp: TabularMDP) -> np.ndarray:
    """X (S, 4): each state's (row, col, goal row, goal col) as floats (the authors' `get_state`). The goal
    is the first `G` cell in row-major order; a grid without one has (0, 0) there."""
    if mdp.coords is None:
        raise ValueError(
            f"'mlp' features need a grid MDP with cell coordinates; {mdp.name or 'this MDP'} has none: use 'tabular'"
        )
    rc = mdp.coords.astype(np.float64)
    goal = np.zeros(2)
    if mdp.kinds is not None:
        goals = np.flatnonzero(mdp.kinds == "G")
        if goals.size:
            goal = rc[goals[0]]
    return np.ascontiguousarray(np.hstack([rc, np.broadcast_to(goal, rc.shape)]))


def shapes(n_in: int, n_out: int) -> list[tuple[int, ...]]:
    """The shapes of W1, b1, W2, b2, W3, b3, in the order of the flat parameter vector (W as (inputs, units))."""
    h1, h2 = HIDDEN
    return [(n_in, h1), (h1,), (h1, h2), (h2,), (h2, n_out), (n_out,)]


def n_params(n_in: int, n_out: int) -> int:
    """The length of the flat parameter vector (4,869 for the actor on a grid, 4,545 for the critic)."""
    return sum(int(np.prod(s)) for s in shapes(n_in, n_out))


def unpack(p: np.ndarray, n_in: int, n_out: int) -> list[np.ndarray]:
    """Views W1, b1, W2, b2, W3, b3 of the flat vector p (writing to them writes to p)."""
    out, at = [], 0
    for s in shapes(n_in, n_out):
        size = int(np.prod(s))
        out.append(p[at : at + size].reshape(s))
        at += size
    return out


def init_params(rng: np.random.Generator, n_in: int, n_out: int, weight_std: float | None) -> np.ndarray:
    """A flat parameter vector: each layer's biases ~ U(±1/√fan_in); its weights ~ N(0, weight_std²), or
    ~ U(±1/√fan_in) too for `weight_std` None (torch's default `nn.Linear`)."""
    p = np.empty(n_params(n_in, n_out))
    layers = unpack(p, n_in, n_out)
    for W, b in zip(layers[0::2], layers[1::2], strict=True):
        bound = 1.0 / np.sqrt(W.shape[0])  # fan_in: the layer's inputs
        W[:] = rng.uniform(-bound, bound, W.shape) if weight_std is None else rng.normal(0.0, weight_std, W.shape)
        b[:] = rng.uniform(-bound, bound, b.shape)
    return p


def init_actor(seed: int, n_actions: int) -> np.ndarray:
    """The actor's initial parameters for a run of `seed` (the same for both methods at one seed)."""
    return init_params(np.random.default_rng([seed, 1]), N_INPUTS, n_actions, INIT_STD)


def init_critic(seed: int) -> np.ndarray:
    """The critic's initial parameters for a run of `seed` (torch's default initialisation, as the authors')."""
    return init_params(np.random.default_rng([seed, 2]), N_INPUTS, 1, None)


def layer(W: np.ndarray, b: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """b + Σ_k Z[:, k] W[k] for each row of Z (B, inputs), summed over k in ascending order: the compiled
    learner's order, so both give the same bits."""
    acc = np.repeat(b[None, :], Z.shape[0], axis=0)
    for k in range(W.shape[0]):
        acc = acc + Z[:, k : k + 1] * W[k]
    return acc


def relu(a: np.ndarray) -> np.ndarray:
    """max(a, 0), with 0 (not -0 or NaN) where a is not > 0 (as the compiled learner)."""
    return np.where(a > 0.0, a, 0.0)


def forward(p: np.ndarray, X: np.ndarray, n_out: int) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """(out (B, n_out), (z1, z2)): the network's outputs for each row of X, and the hidden layers' ReLU
    outputs z1 = relu(x W1 + b1), z2 = relu(z1 W2 + b2) that backprop reads."""
    W1, b1, W2, b2, W3, b3 = unpack(p, X.shape[1], n_out)
    z1 = relu(layer(W1, b1, X))
    z2 = relu(layer(W2, b2, z1))
    return layer(W3, b3, z2), (z1, z2)


def backward(p: np.ndarray, X: np.ndarray, cache, G: np.ndarray) -> np.ndarray:
    """Σ_b Σ_k G[b, k] ∂out_k(x_b)/∂p as a flat vector like p: backprop of the output gradients G (B, n_out)
    through the network at the inputs X, whose hidden outputs `forward` gave (`cache`). A ReLU's derivative
    at 0 is taken as 0 (as torch)."""
    z1, z2 = cache
    n_out = G.shape[1]
    _, _, W2, _, W3, _ = unpack(p, X.shape[1], n_out)
    d2 = (G @ W3.T) * (z2 > 0.0)  # ∂/∂(z1 W2 + b2)
    d1 = (d2 @ W2.T) * (z1 > 0.0)  # ∂/∂(x W1 + b1)
    parts = [X.T @ d1, d1.sum(axis=0), z1.T @ d2, d2.sum(axis=0), z2.T @ G, G.sum(axis=0)]
    return np.concatenate([q.ravel() for q in parts])


def policy_logits(theta: np.ndarray, X: np.ndarray, n_actions: int) -> np.ndarray:
    """The actor's logits for every state (S, A): the policy table π(a|s) = softmax of its rows."""
    return forward(theta, X, n_actions)[0]


def values(omega: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The critic's V_ω(s) for every state (S,)."""
    return forward(omega, X, 1)[0][:, 0]
