"""TabularMDP: the grid dynamics of docs/design.md §2, the gymnasium toy_text import, validation."""

import gymnasium as gym
import numpy as np
import pytest

from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact

STAY, UP, DOWN, LEFT, RIGHT = range(5)


def _state(mdp, r, c):
    return int(np.flatnonzero((mdp.coords == (r, c)).all(axis=1))[0])


def _outcomes(mdp, s, a):
    """{(next, reward): prob} of one (s, a), from the outcome tables."""
    out = {}
    for p, n, r in zip(mdp.out_prob[s, a], mdp.out_next[s, a], mdp.out_reward[s, a], strict=True):
        if p > 0:
            out[(int(n), float(r))] = out.get((int(n), float(r)), 0.0) + float(p)
    return out


def _check_consistent(mdp):
    """Rows sum to one, R finite, outcome tables' marginals are P and R."""
    assert np.allclose(mdp.P.sum(axis=2), 1.0, atol=1e-12) and np.all(mdp.P >= 0)
    assert np.all(np.isfinite(mdp.R))
    assert np.isclose(mdp.initial.sum(), 1.0)
    P = np.zeros_like(mdp.P)
    for s in range(mdp.n_states):
        for a in range(mdp.n_actions):
            np.add.at(P[s, a], mdp.out_next[s, a], mdp.out_prob[s, a])
    assert np.allclose(P, mdp.P, atol=1e-12)
    assert np.allclose((mdp.out_prob * mdp.out_reward).sum(axis=2), mdp.R, atol=1e-12)


# -- grids ------------------------------------------------------------------------------------------
def test_states_are_non_wall_cells_row_major():
    g = GridSpec.from_text("S.#\n#.G", name="tiny")
    mdp = TabularMDP.from_grid(g)
    assert mdp.n_states == 4 and mdp.n_actions == 5
    assert mdp.coords.tolist() == [[0, 0], [0, 1], [1, 1], [1, 2]]
    assert mdp.kinds.tolist() == ["S", ".", ".", "G"]
    assert mdp.shape == (2, 3) and mdp.name == "tiny" and mdp.grid is g
    assert mdp.start_state == 0 and mdp.initial.tolist() == [1, 0, 0, 0]
    assert mdp.reachable.tolist() == [True, True, True, False]  # the goal cell is never occupied


def test_moves_walls_and_border():
    mdp = TabularMDP.from_grid("S..\n.#.\n..G")
    centre_top = _state(mdp, 0, 1)
    assert _outcomes(mdp, centre_top, STAY) == {(centre_top, 0.0): 1.0}
    assert _outcomes(mdp, centre_top, UP) == {(centre_top, 0.0): 1.0}  # border
    assert _outcomes(mdp, centre_top, DOWN) == {(centre_top, 0.0): 1.0}  # wall
    assert _outcomes(mdp, centre_top, LEFT) == {(_state(mdp, 0, 0), 0.0): 1.0}
    assert _outcomes(mdp, centre_top, RIGHT) == {(_state(mdp, 0, 2), 0.0): 1.0}
    assert _outcomes(mdp, _state(mdp, 1, 0), DOWN) == {(_state(mdp, 2, 0), 0.0): 1.0}


def test_goal_and_trap_pay_and_return_to_start():
    g = GridSpec.from_text("S.H\n..G", goal_reward=2.5, trap_reward=-0.5)
    mdp = TabularMDP.from_grid(g)
    start = mdp.start_state
    assert _outcomes(mdp, _state(mdp, 0, 1), RIGHT) == {(start, -0.5): 1.0}
    assert _outcomes(mdp, _state(mdp, 1, 1), RIGHT) == {(start, 2.5): 1.0}
    assert mdp.R[_state(mdp, 1, 1), RIGHT] == 2.5
    assert not mdp.reachable[_state(mdp, 0, 2)] and not mdp.reachable[_state(mdp, 1, 2)]


def test_slip_replaces_the_action_by_a_uniform_one():
    p = 0.3
    mdp = TabularMDP.from_grid(GridSpec.from_text("S..\n...\n..G", slip=p))
    c = _state(mdp, 1, 1)
    targets = [c, _state(mdp, 0, 1), _state(mdp, 2, 1), _state(mdp, 1, 0), _state(mdp, 1, 2)]
    for a in range(5):
        expected = np.zeros(mdp.n_states)
        for b in range(5):
            expected[targets[b]] += (1 - p) * (a == b) + p / 5
        assert np.allclose(mdp.P[c, a], expected)
    # a slippery step toward the goal pays only when it lands there
    near = _state(mdp, 2, 1)
    out = _outcomes(mdp, near, RIGHT)
    assert np.isclose(out[(mdp.start_state, 1.0)], 1 - p + p / 5)
    assert np.isclose(mdp.R[near, RIGHT], 1 - p + p / 5)
    assert np.isclose(sum(v for (n, r), v in out.items() if r == 0.0), p * 4 / 5)


def test_sticky_cell_holds_the_agent():
    mdp = TabularMDP.from_grid(GridSpec.from_text("S~.\n..G", stick=0.75))
    s = _state(mdp, 0, 1)
    assert _outcomes(mdp, s, STAY) == {(s, 0.0): 1.0}
    assert _outcomes(mdp, s, RIGHT) == {(s, 0.0): 0.75, (_state(mdp, 0, 2), 0.0): 0.25}
    assert _outcomes(mdp, s, UP) == {(s, 0.0): 1.0}  # the border: stays either way
    # entering a sticky cell is an ordinary move
    assert _outcomes(mdp, mdp.start_state, RIGHT) == {(s, 0.0): 1.0}


def test_sticky_and_slip_compose():
    p, k = 0.5, 0.6
    mdp = TabularMDP.from_grid(GridSpec.from_text("S~.\n..G", slip=p, stick=k))
    s = _state(mdp, 0, 1)
    right = (1 - p) + p / 5  # the effective action is `right`
    moves = 1 - p / 5  # any effective action other than stay
    assert np.isclose(mdp.P[s, RIGHT, _state(mdp, 0, 2)], right * (1 - k))
    assert np.isclose(mdp.P[s, RIGHT, s], 1 - (1 - k) * (moves - p / 5))  # only left/right/down can leave


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_consistent_mdps(name):
    mdp = TabularMDP.from_grid(name)  # a preset name works too
    assert mdp.grid == PRESETS[name]
    _check_consistent(mdp)
    n_walls = PRESETS[name].to_text().count("#")
    assert mdp.n_states == PRESETS[name].shape[0] * PRESETS[name].shape[1] - n_walls
    pi = exact.uniform_policy(mdp)
    J_star, policy = exact.optimal_average_reward(mdp)
    assert exact.average_reward(mdp, pi) <= J_star
    assert np.isclose(exact.average_reward(mdp, policy), J_star, rtol=1e-9)


def test_arrays_are_read_only():
    mdp = TabularMDP.from_grid("SG")
    for x in (mdp.P, mdp.R, mdp.initial, mdp.out_prob, mdp.out_next, mdp.out_reward, mdp.reachable):
        with pytest.raises(ValueError):
            x.flat[0] = 0


# -- the constructor validates ----------------------------------------------------------------------
def test_constructor_from_arrays_builds_outcomes():
    P = np.array([[[0.5, 0.5]], [[1.0, 0.0]]])
    mdp = TabularMDP(P, [[1.0], [0.0]], [1, 0])
    _check_consistent(mdp)
    assert mdp.shape is None and mdp.coords is None and mdp.kinds is None and mdp.grid is None
    assert mdp.reachable.tolist() == [True, True]


@pytest.mark.parametrize(
    "P, R, initial, fragment",
    [
        (np.ones((2, 2)), np.zeros((2, 1)), [1, 0], "P must have shape"),
        (np.ones((2, 1, 3)) / 3, np.zeros((2, 1)), [1, 0], "P must have shape"),
        (np.full((2, 1, 2), 0.5), np.zeros((1, 2)), [1, 0], "R must have shape"),
        (np.full((2, 1, 2), 0.5), np.zeros((2, 1)), [1, 0, 0], "initial must have shape"),
        (np.full((2, 1, 2), 0.6), np.zeros((2, 1)), [1, 0], "P[0, 0, :] has sum 1.2"),
        (np.array([[[1.5, -0.5]], [[0.5, 0.5]]]), np.zeros((2, 1)), [1, 0], "minimum -0.5"),
        (np.full((2, 1, 2), 0.5), np.zeros((2, 1)), [0.5, 0.6], "initial must be a probability vector"),
        (np.full((2, 1, 2), 0.5), np.array([[np.nan], [0]]), [1, 0], "finite"),
    ],
)
def test_constructor_rejects(P, R, initial, fragment):
    with pytest.raises(ValueError) as info:
        TabularMDP(P, R, initial)
    assert fragment in str(info.value)


def test_constructor_rejects_inconsistent_outcomes():
    P = np.full((2, 1, 2), 0.5)
    R = np.zeros((2, 1))
    good = (np.full((2, 1, 2), 0.5), np.array([[[0, 1]], [[0, 1]]]), np.zeros((2, 1, 2)))
    TabularMDP(P, R, [1, 0], outcomes=good)
    with pytest.raises(ValueError, match="disagree"):
        TabularMDP(P, R, [1, 0], outcomes=(good[0], np.zeros((2, 1, 2), dtype=int), good[2]))
    with pytest.raises(ValueError, match="disagree"):
        TabularMDP(P, R, [1, 0], outcomes=(good[0], good[1], np.ones((2, 1, 2))))
    with pytest.raises(ValueError, match="out of range"):
        TabularMDP(P, R, [1, 0], outcomes=(good[0], good[1] + 1, good[2]))
    with pytest.raises(ValueError, match="shape"):
        TabularMDP(P, R, [1, 0], outcomes=(good[0][:, :, :1], good[1], good[2]))


# -- gymnasium toy_text ------------------------------------------------------------------------------
GYM = [
    ("FrozenLake-v1", {}),
    ("FrozenLake-v1", {"is_slippery": False}),
    ("FrozenLake-v1", {"map_name": "8x8"}),
    ("CliffWalking-v1", {}),
    ("Taxi-v4", {}),
]


@pytest.mark.parametrize("env_id, kwargs", GYM, ids=[f"{e}{k}" for e, k in GYM])
def test_from_gymnasium_is_consistent(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    mdp = TabularMDP.from_gymnasium(env)
    _check_consistent(mdp)
    assert mdp.n_states == env.observation_space.n and mdp.n_actions == env.action_space.n
    assert mdp.name == env_id
    assert np.allclose(mdp.initial, env.unwrapped.initial_state_distrib)
    pi = exact.uniform_policy(mdp)
    J_star, policy = exact.optimal_average_reward(mdp)
    assert exact.average_reward(mdp, pi) <= J_star
    assert np.isclose(exact.average_reward(mdp, policy), J_star, rtol=1e-9)
    if mdp.coords is not None:  # a layout must really be one: a cell per state, inside the shape
        assert mdp.coords.shape == (mdp.n_states, 2)
        assert np.all(mdp.coords >= 0) and np.all(mdp.coords < np.array(mdp.shape))
        assert mdp.kinds is None or len(mdp.kinds) == mdp.n_states


def test_frozenlake_non_slippery_closed_form():
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", is_slippery=False))
    # the goal is 6 moves from the start; reaching it restarts, so the best policy earns 1 every 6 steps
    J_star, _ = exact.optimal_average_reward(mdp)
    assert abs(J_star - 1 / 6) < 1e-12
    # the same number from our own FrozenLake map (with the paper's five actions)
    assert abs(exact.optimal_average_reward(TabularMDP.from_grid("frozenlake-4x4"))[0] - 1 / 6) < 1e-12
    assert "".join(mdp.kinds) == PRESETS["frozenlake-4x4"].to_text().replace("\n", "")
    # the terminal step onto G (state 15) is redirected to the start with its reward
    assert _outcomes(mdp, 14, 2) == {(0, 1.0): 1.0}  # action 2 = right in FrozenLake
    assert _outcomes(mdp, 4, 1) == {(8, 0.0): 1.0}  # (1, 0) down -> (2, 0): an ordinary move
    assert _outcomes(mdp, 1, 1) == {(0, 0.0): 1.0}  # (0,1) down -> hole (1,1): terminal, back to start


def test_cliffwalking_closed_form():
    mdp = TabularMDP.from_gymnasium(gym.make("CliffWalking-v1"))
    # every step costs 1 (the cliff 100 and a return to the start), the goal step too: J* = -1
    J_star, _ = exact.optimal_average_reward(mdp)
    assert abs(J_star + 1) < 1e-12
    assert mdp.shape == (4, 12) and mdp.kinds is None
    assert mdp.R.min() == -100.0


def test_taxi_has_no_map_layout():
    mdp = TabularMDP.from_gymnasium(gym.make("Taxi-v4"))
    # Taxi's `desc` is a 7×11 picture of 500 states, not one cell per state
    assert mdp.shape is None and mdp.coords is None and mdp.kinds is None
    assert mdp.n_states == 500 and mdp.n_actions == 6
    assert mdp.reachable.sum() == 400  # passenger-in-taxi-at-destination states are terminal only


def test_from_gymnasium_needs_a_model():
    with pytest.raises(ValueError, match="no tabular model"):
        TabularMDP.from_gymnasium(gym.make("CartPole-v1"))
