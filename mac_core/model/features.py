"""The state features φ of an MDP: one-hot ("tabular"), the cell's coordinates ("coords"), or the inputs of
the authors' networks ("mlp": actor and critic are two-layer ReLU networks on them, `network.py`)."""

from __future__ import annotations

import math

import numpy as np

from . import network
from .mdp import TabularMDP

FEATURES = ("tabular", "coords", "mlp")


# -- one-hot --------------------------------------------------------------------------------------------
def one_hot(n: int) -> np.ndarray:
    """The n×n identity (φ(s) = e_s) as a read-only view of 2n - 1 numbers: row s starts s places before
    the single 1. On a 60×60 grid np.eye would hold 104 MB per training; this holds 58 kB."""
    z = np.zeros(2 * n - 1)
    z[n - 1] = 1.0
    step = z.itemsize
    return np.lib.stride_tricks.as_strided(z[n - 1 :], shape=(n, n), strides=(-step, step), writeable=False)


def is_one_hot(phi: np.ndarray) -> bool:
    """Is Φ the identity (the "tabular" features, as `one_hot` or a dense np.eye)? Then Φω is ω itself."""
    n = phi.shape[0]
    if phi.ndim != 2 or phi.shape != (n, n):
        return False
    if phi.strides == (-phi.itemsize, phi.itemsize) and phi.base is not None:
        return bool(phi[0, 0] == 1.0 and (n == 1 or phi[1, 0] == 0.0) and np.count_nonzero(phi[0]) == 1)
    return bool(np.all(np.diagonal(phi) == 1.0) and np.count_nonzero(phi) == n)


def features(mdp: TabularMDP, kind: str) -> np.ndarray:
    """Φ (S, k) with ‖φ(s)‖ <= 1 (the paper's assumption): "tabular" one-hot (k = S), or "coords":
    (row/(rows-1), col/(cols-1), 1)/√3 (k = 3; a coordinate of a 1-wide grid is 0). For "mlp" it is the
    networks' inputs X (S, 4), (row, col, goal row, goal col) (`network.inputs`), not a linear feature map."""
    if kind == "tabular":
        return one_hot(mdp.n_states)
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
    if kind == "mlp":
        return network.inputs(mdp)
    raise ValueError(f"unknown features {kind!r}; choose one of {', '.join(FEATURES)}")
