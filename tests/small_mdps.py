"""Tiny hand-made MDPs shared by the hand-worked learner tests (imported by name: tests/ is on the path)."""

import numpy as np

from mac_core.model.mdp import TabularMDP


def two_state() -> TabularMDP:
    """Two states, two actions; action 0 stays, action 1 moves to the other state. Reward 1 for leaving state 0."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[1, 0, 1] = 1.0
    P[0, 1, 1] = P[1, 1, 0] = 1.0
    R = np.array([[0.0, 1.0], [0.0, 0.0]])
    return TabularMDP(P, R, [1.0, 0.0])
