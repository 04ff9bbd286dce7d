"""Exact diagnostics (docs/design.md §3) against closed forms, docs/design.md §2's sanity numbers, brute force and finite differences."""

import itertools
import math
import time
import zlib

import gymnasium as gym
import numpy as np
import pytest

from mac_core.model.grid import PRESETS, GridSpec, empty_grid
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact


def chain(P, r, initial=None):
    """A one-action MDP: the Markov chain P with reward r."""
    P = np.asarray(P, dtype=float)
    n = len(P)
    initial = np.eye(n)[0] if initial is None else initial
    return TabularMDP(P[:, None, :], np.asarray(r, dtype=float)[:, None], initial)


def one(mdp):
    return np.ones((mdp.n_states, 1))


def brute_tau(mdp, pi, eps=0.25, cap=10_000):
    """τ_mix by plain powering, float64, over the reachable states."""
    P, _ = exact.policy_chain(mdp, pi)
    reach = mdp.reachable
    P = P[np.ix_(reach, reach)]
    d = exact.stationary_distribution(mdp, pi)[reach]
    M = np.eye(len(d))
    for t in range(cap + 1):
        if 0.5 * np.abs(M - d).sum(axis=1).max() <= eps:
            return t
        M = M @ P
    return None


def max_tv(mdp, pi, t):
    P, _ = exact.policy_chain(mdp, pi)
    reach = mdp.reachable
    d = exact.stationary_distribution(mdp, pi)[reach]
    return 0.5 * np.abs(np.linalg.matrix_power(P[np.ix_(reach, reach)], t) - d).sum(axis=1).max()


def toward_goal(mdp, beta):
    """θ[s, down] = β off the bottom row, else θ[s, right] = β (docs/design.md §2's sharpening policy)."""
    theta = np.zeros((mdp.n_states, mdp.n_actions))
    bottom = mdp.shape[0] - 1
    for s, (r, _) in enumerate(mdp.coords):
        theta[s, 2 if r < bottom else 4] = beta
    return theta


# -- closed forms: two-state chains ------------------------------------------------------------------
@pytest.mark.parametrize("a, b, tau", [(0.1, 0.3, 3), (0.7, 0.9, 2), (0.5, 0.5, 1), (0.2, 0.2, 2), (0.01, 0.02, 33)])
def test_two_state_chain(a, b, tau):
    # P = [[1-a, a], [b, 1-b]], reward 1 in state 0: d = (b, a)/(a+b), J = b/(a+b);
    # P^t(s,.) - d = λ^t (±...), λ = 1-a-b, so max_s TV(t) = |λ|^t max(a, b)/(a+b).
    mdp = chain([[1 - a, a], [b, 1 - b]], [1.0, 0.0])
    pi = one(mdp)
    assert np.allclose(exact.stationary_distribution(mdp, pi), [b / (a + b), a / (a + b)], atol=1e-15)
    assert math.isclose(exact.average_reward(mdp, pi), b / (a + b), rel_tol=1e-14)
    lam, c = abs(1 - a - b), max(a, b) / (a + b)
    assert tau == math.ceil(math.log(0.25 / c) / math.log(lam)) if lam > 0 else tau == 1
    assert exact.mixing_time(mdp, pi) == tau
    # V: V0 - V1 = 1/(a+b) and d.V = 0  =>  V = (a, -b)/(a+b)^2
    V, Q = exact.differential_values(mdp, pi)
    assert np.allclose(V, [a / (a + b) ** 2, -b / (a + b) ** 2], atol=1e-14)
    assert np.allclose(Q[:, 0], V, atol=1e-14)  # one action: Q = V


def test_two_state_two_action_mdp():
    # actions: 0 stay, 1 switch; reward 1 for being in state 0 (any action); start in state 1
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[1, 0, 1] = 1.0
    P[0, 1, 1] = P[1, 1, 0] = 1.0
    mdp = TabularMDP(P, [[1.0, 1.0], [0.0, 0.0]], [0.0, 1.0])
    pi = exact.uniform_policy(mdp)  # every row of P_π is (1/2, 1/2): mixed after one step
    assert np.allclose(exact.stationary_distribution(mdp, pi), [0.5, 0.5])
    assert math.isclose(exact.average_reward(mdp, pi), 0.5)
    assert exact.mixing_time(mdp, pi) == 1
    J_star, policy = exact.optimal_average_reward(mdp)
    assert abs(J_star - 1.0) < 1e-12
    assert policy.tolist() == [[1, 0], [0, 1]]  # stay in 0, leave 1
    # π(switch) = p in both states: d = (1/2, 1/2) whatever p, so J = 1/2 and ∇J = 0
    theta = np.array([[0.3, -1.0], [2.0, 0.5]])
    g = exact.policy_gradient(mdp, theta)
    pi = exact.softmax(theta)
    d0 = pi[1, 1] / (pi[0, 1] + pi[1, 1])  # two-state closed form with a = π(switch|0), b = π(switch|1)
    assert math.isclose(exact.average_reward(mdp, pi), d0)
    assert np.allclose(g, _fd_grad(mdp, theta), rtol=1e-7, atol=1e-11)


def test_periodic_flip_never_mixes_and_returns_quickly():
    mdp = chain([[0, 1], [1, 0]], [1, 0])
    pi = one(mdp)
    assert np.allclose(exact.stationary_distribution(mdp, pi), [0.5, 0.5])
    assert math.isclose(exact.average_reward(mdp, pi), 0.5)
    t0 = time.perf_counter()
    assert exact.mixing_time(mdp, pi) is None
    assert exact.mixing_time(mdp, pi, cap=10**12) is None
    assert time.perf_counter() - t0 < 0.5
    assert abs(exact.optimal_average_reward(mdp)[0] - 0.5) < 1e-12  # RVI converges thanks to ½(I + P)
    ts, tv = exact.tv_curve(mdp, pi, 5)
    assert ts.tolist() == [0, 1, 2, 3, 4, 5] and np.allclose(tv, 0.5)


def test_mixing_time_cap_is_respected():
    a = 1e-4  # λ = 1 - 2a; max TV(t) = λ^t / 2 <= 1/4  <=>  t >= ln 2 / -ln λ = 3465.4
    mdp = chain([[1 - a, a], [a, 1 - a]], [1, 0])
    pi = one(mdp)
    tau = math.ceil(math.log(2) / -math.log(1 - 2 * a))
    assert tau == 3466
    assert exact.mixing_time(mdp, pi) == tau
    assert exact.mixing_time(mdp, pi, cap=tau) == tau
    assert exact.mixing_time(mdp, pi, cap=tau - 1) is None
    assert exact.mixing_time(mdp, pi, cap=1000) is None
    assert exact.mixing_time(mdp, pi, eps=0.49) == math.ceil(math.log(1 / 0.98) / -math.log(1 - 2 * a))
    with pytest.raises(ValueError):
        exact.mixing_time(mdp, pi, eps=0)


def test_single_state():
    mdp = chain([[1.0]], [0.7])
    assert exact.mixing_time(mdp, one(mdp)) == 0
    assert exact.average_reward(mdp, one(mdp)) == pytest.approx(0.7)
    assert exact.optimal_average_reward(mdp)[0] == pytest.approx(0.7, abs=1e-12)


# -- docs/design.md §2 sanity numbers --------------------------------------------------------------------------
@pytest.mark.parametrize("n, J_star, J_unif, tau", [(6, 1 / 10, 0.004697, 23), (10, 1 / 18, 0.001328, 64)])
def test_paper_grid_sanity_numbers(n, J_star, J_unif, tau):
    mdp = TabularMDP.from_grid(PRESETS[f"paper-{n}x{n}"])
    pi = exact.uniform_policy(mdp)
    assert abs(exact.optimal_average_reward(mdp)[0] - J_star) < 1e-12
    assert abs(exact.average_reward(mdp, pi) - J_unif) < 5e-7
    assert exact.mixing_time(mdp, pi) == tau
    assert brute_tau(mdp, pi) == tau


def test_uniform_J_more_digits():
    # pinned from this implementation, checked against the rounded values of docs/design.md §2 above and an independent
    # power-iteration estimate of d below
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    pi = exact.uniform_policy(mdp)
    P, r = exact.policy_chain(mdp, pi)
    x = mdp.initial.copy()
    for _ in range(20_000):
        x = 0.5 * (x + x @ P)
    assert math.isclose(x @ r, exact.average_reward(mdp, pi), rel_tol=1e-10)
    assert math.isclose(exact.average_reward(mdp, pi), 0.004696840307429544, rel_tol=1e-12)


@pytest.mark.parametrize("beta, tau", [(0, 64), (4, 128), (6, 846)])
def test_mixing_time_grows_as_the_policy_sharpens(beta, tau):
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    pi = exact.softmax(toward_goal(mdp, beta))
    assert exact.mixing_time(mdp, pi) == tau
    # bracket by direct powering in float64 (docs/design.md §2: 846, not 847 for β=6: the TV at 846 is already 0.249934)
    assert max_tv(mdp, pi, tau) <= 0.25 < max_tv(mdp, pi, tau - 1)
    if beta == 6:
        assert abs(max_tv(mdp, pi, 846) - 0.249934) < 1e-6


# -- mixing time against brute force --------------------------------------------------------------------
BRUTE = [
    ("paper-6x6", {}),
    ("two-rooms", {"slip": 0.2}),
    ("maze", {}),
    ("frozenlake-4x4", {"slip": 0.1}),
    ("S.~.\n.H#.\n~..G", {"stick": 0.5}),
]


@pytest.mark.parametrize("name, params", BRUTE)
@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_mixing_time_matches_brute_force(name, params, scale):
    spec = PRESETS[name] if name in PRESETS else GridSpec.from_text(name)
    mdp = TabularMDP.from_grid(GridSpec.from_text(spec.to_text(), **params))
    rng = np.random.default_rng([zlib.crc32(name.encode()), int(10 * scale)])
    for _ in range(3):
        pi = exact.softmax(scale * rng.normal(size=(mdp.n_states, mdp.n_actions)))
        tau = brute_tau(mdp, pi)  # None when beyond the common cap of 10^4
        assert exact.mixing_time(mdp, pi) == tau
        assert exact.mixing_time(mdp, pi, eps=0.1) == brute_tau(mdp, pi, eps=0.1)


def test_mixing_time_float32_path_on_a_big_grid():
    mdp = TabularMDP.from_grid(empty_grid(22))  # 483 reachable states: above the float32 threshold
    assert mdp.reachable.sum() > exact.MIX_FLOAT32_ABOVE
    pi = exact.softmax(np.random.default_rng(1).normal(size=(mdp.n_states, mdp.n_actions)))
    tau = exact.mixing_time(mdp, pi)
    assert max_tv(mdp, pi, tau) <= 0.25 < max_tv(mdp, pi, tau - 1)


def test_tv_curve_agrees_with_mixing_time():
    mdp = TabularMDP.from_grid(PRESETS["two-rooms"])
    pi = exact.uniform_policy(mdp)
    tau = exact.mixing_time(mdp, pi)
    ts, tv = exact.tv_curve(mdp, pi, tau, points=tau + 1)
    assert ts.tolist() == list(range(tau + 1))
    assert tv[0] > 0.9 and tv[-1] <= 0.25 < tv[-2]
    assert np.all(np.diff(tv) <= 1e-12)  # non-increasing
    ts, tv = exact.tv_curve(mdp, pi, 1000, points=10)
    assert ts.tolist() == list(range(0, 1001, 100))


# -- gradient against finite differences ----------------------------------------------------------------
def _fd_grad(mdp, theta, h=1e-5):
    g = np.zeros_like(theta)
    for idx in np.ndindex(theta.shape):
        tp, tm = theta.copy(), theta.copy()
        tp[idx] += h
        tm[idx] -= h
        g[idx] = (exact.average_reward(mdp, exact.softmax(tp)) - exact.average_reward(mdp, exact.softmax(tm))) / (2 * h)
    return g


FD_GRIDS = [
    ("paper-6x6", {}),
    ("S..#.\n.#...\n..H.G", {"slip": 0.2, "trap_reward": -0.5}),
    ("S~.\n.~H\n..G", {"stick": 0.7, "slip": 0.05}),
    ("frozenlake-4x4", {"goal_reward": 2.0}),
]


@pytest.mark.parametrize("name, params", FD_GRIDS)
def test_gradient_matches_finite_differences(name, params):
    spec = PRESETS[name] if name in PRESETS else GridSpec.from_text(name)
    mdp = TabularMDP.from_grid(GridSpec.from_text(spec.to_text(), **params))
    rng = np.random.default_rng(7)
    for _ in range(2):
        theta = rng.normal(size=(mdp.n_states, mdp.n_actions))
        g = exact.policy_gradient(mdp, theta)
        fd = _fd_grad(mdp, theta)
        assert np.linalg.norm(g - fd) <= 1e-6 * np.linalg.norm(g)
        assert np.all(g[~mdp.reachable] == 0)


def test_gradient_on_gymnasium_frozenlake_slippery():
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"))
    theta = np.random.default_rng(3).normal(size=(mdp.n_states, mdp.n_actions))
    g = exact.policy_gradient(mdp, theta)
    assert np.linalg.norm(g - _fd_grad(mdp, theta)) <= 1e-6 * np.linalg.norm(g)


def test_gradient_is_zero_at_the_optimum_direction_limit():
    # on the 6x6 grid, pushing the toward-goal policy harder increases J: the gradient agrees in sign
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    theta = toward_goal(mdp, 2.0)
    g = exact.policy_gradient(mdp, theta)
    direction = toward_goal(mdp, 1.0)
    assert (g * direction).sum() > 0
    J = [exact.average_reward(mdp, exact.softmax(toward_goal(mdp, b))) for b in (0, 2, 4, 8, 16)]
    assert np.all(np.diff(J) > 0) and J[-1] < 0.1 and abs(J[-1] - 0.1) < 1e-3


# -- differential values, diagnose, the TD fixed point ------------------------------------------------------
VALUE_CASES = [("paper-6x6", {}), ("bottleneck", {"slip": 0.1}), ("S.H\n#.~\n..G", {"slip": 0.3})]


@pytest.mark.parametrize("name, params", VALUE_CASES)
def test_differential_values(name, params):
    spec = PRESETS[name] if name in PRESETS else GridSpec.from_text(name)
    mdp = TabularMDP.from_grid(GridSpec.from_text(spec.to_text(), stick=spec.stick, **params))
    theta = np.random.default_rng(11).normal(size=(mdp.n_states, mdp.n_actions))
    pi = exact.softmax(theta)
    P, r = exact.policy_chain(mdp, pi)
    d = exact.stationary_distribution(mdp, pi)
    J = exact.average_reward(mdp, pi)
    V, Q = exact.differential_values(mdp, pi)
    reach = mdp.reachable
    assert np.allclose(d @ P, d, atol=1e-14) and math.isclose(J, d @ r)
    assert np.allclose(((np.eye(len(V)) - P) @ V)[reach], (r - J)[reach], atol=1e-10)
    assert abs(d @ V) < 1e-12
    assert np.allclose(Q, mdp.R - J + mdp.P @ V, atol=1e-12)
    assert np.allclose((pi * Q).sum(axis=1)[reach], V[reach], atol=1e-10)  # Σ_a π Q = V
    diag = exact.diagnose(mdp, theta)
    assert math.isclose(diag.J, J, rel_tol=1e-12)
    assert np.allclose(diag.d, d) and np.allclose(diag.V, V) and np.allclose(diag.Q, Q)
    assert np.allclose(diag.grad, exact.policy_gradient(mdp, theta))
    assert math.isclose(diag.grad_norm, np.linalg.norm(diag.grad))


def test_td_fixed_point_one_hot_recovers_V_up_to_a_constant():
    mdp = TabularMDP.from_grid(GridSpec.from_text(PRESETS["two-rooms"].to_text(), slip=0.1))
    pi = exact.softmax(np.random.default_rng(5).normal(size=(mdp.n_states, mdp.n_actions)))
    phi = np.eye(mdp.n_states)
    omega = exact.td_fixed_point(mdp, pi, phi)
    V, _ = exact.differential_values(mdp, pi)
    d = exact.stationary_distribution(mdp, pi)
    scale = np.sqrt(d @ V**2)
    assert exact.critic_error(mdp, pi, phi, omega) < 1e-9 * scale
    # the error ignores constants but not shapes
    assert exact.critic_error(mdp, pi, phi, V + 3.0) < 1e-12 * max(1, scale)
    assert math.isclose(exact.critic_error(mdp, pi, phi, np.zeros(mdp.n_states)), scale, rel_tol=1e-9)


def test_td_fixed_point_low_dimensional_features():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    rng = np.random.default_rng(2)
    pi = exact.softmax(rng.normal(size=(mdp.n_states, mdp.n_actions)))
    rows, cols = mdp.coords.T / 5.0
    phi = np.stack([rows, cols, rows * cols, rows**2, cols**2], axis=1)  # no constant feature: A invertible
    omega = exact.td_fixed_point(mdp, pi, phi)
    P, r = exact.policy_chain(mdp, pi)
    d = exact.stationary_distribution(mdp, pi)
    J = d @ r
    A = phi.T @ np.diag(d) @ (phi - P @ phi)
    b = phi.T @ np.diag(d) @ (r - J)
    assert np.allclose(A @ omega, b, atol=1e-14)
    assert np.linalg.matrix_rank(A) == 5
    err = exact.critic_error(mdp, pi, phi, omega)
    V, _ = exact.differential_values(mdp, pi)
    assert 0 < err < np.sqrt(d @ V**2)  # better than nothing, not exact
    # passing V and d gives the same number
    assert math.isclose(exact.critic_error(mdp, pi, phi, omega, V=V, d=d), err)


# -- J* -----------------------------------------------------------------------------------------------------
def test_optimal_average_reward_matches_enumeration_of_deterministic_policies():
    rng = np.random.default_rng(4)
    for _ in range(5):
        n_s, n_a = 4, 3
        P = rng.dirichlet(np.ones(n_s) * 0.5, size=(n_s, n_a))
        R = rng.normal(size=(n_s, n_a))
        mdp = TabularMDP(P, R, np.eye(n_s)[0])
        best = max(
            exact.average_reward(mdp, np.eye(n_a)[list(acts)]) for acts in itertools.product(range(n_a), repeat=n_s)
        )
        J_star, policy = exact.optimal_average_reward(mdp)
        assert abs(J_star - best) < 1e-9
        assert abs(exact.average_reward(mdp, policy) - best) < 1e-9


@pytest.mark.parametrize(
    "spec, J_star",
    [
        (empty_grid(30), 1 / 58),
        (empty_grid(3, 17), 1 / 18),
        (PRESETS["two-rooms"], 1 / 12),
        (PRESETS["four-rooms"], 1 / 20),
        (PRESETS["maze"], 1 / 26),
        (PRESETS["bottleneck"], 1 / 29),  # 28 steps + stick/(1-stick) = 1 expected wait on the sticky cell
        (GridSpec.from_text(PRESETS["bottleneck"].to_text(), stick=0.9), 1 / 37),
        (GridSpec.from_text("S.G", goal_reward=3.0), 3 / 2),
        (GridSpec.from_text("SH\n.G", trap_reward=5.0), 5.0),  # the trap pays more: step into it every time
        (GridSpec.from_text("SG", goal_reward=-1.0), 0.0),  # never go there
    ],
)
def test_optimal_average_reward_closed_forms(spec, J_star):
    assert abs(exact.optimal_average_reward(TabularMDP.from_grid(spec))[0] - J_star) < 1e-12


def test_optimal_average_reward_with_slip_is_bounded_by_the_value_of_its_policy():
    mdp = TabularMDP.from_grid(GridSpec.from_text(PRESETS["four-rooms"].to_text(), slip=0.3))
    J_star, policy = exact.optimal_average_reward(mdp)
    assert math.isclose(exact.average_reward(mdp, policy), J_star, rel_tol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert exact.average_reward(mdp, exact.softmax(3 * rng.normal(size=policy.shape))) <= J_star


# -- policies that do not have full support -------------------------------------------------------------------
def test_stay_everywhere_is_handled_exactly():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    stay = np.zeros((mdp.n_states, mdp.n_actions))
    stay[:, 0] = 1.0
    d = exact.stationary_distribution(mdp, stay)
    assert d[mdp.start_state] == 1.0 and d.sum() == 1.0
    assert exact.average_reward(mdp, stay) == 0.0
    assert exact.mixing_time(mdp, stay) is None  # every other state stays where it is


def test_several_closed_classes_give_the_limit_from_the_initial_state():
    # 0 -> 1 (p .3) or 2 (p .7); 1 and 2 flip-flop between themselves... 1 <-> 3 and 2 absorbing
    P = np.zeros((4, 4))
    P[0, 1], P[0, 2] = 0.3, 0.7
    P[1, 3] = P[3, 1] = 1.0
    P[2, 2] = 1.0
    mdp = chain(P, [0.0, 1.0, 0.5, 0.0])
    d = exact.stationary_distribution(mdp, one(mdp))
    assert np.allclose(d, [0.0, 0.15, 0.7, 0.15], atol=1e-14)
    assert math.isclose(exact.average_reward(mdp, one(mdp)), 0.15 + 0.35)


def test_deterministic_path_policy_on_a_grid():
    # the shortest-path policy: one recurrent cycle S -> ... -> G -> S, all other states transient
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    pi = exact.softmax(toward_goal(mdp, 800.0))
    assert np.all((pi == 0) | (pi == 1))
    assert abs(exact.average_reward(mdp, pi) - 1 / 18) < 1e-12
    d = exact.stationary_distribution(mdp, pi)
    assert np.count_nonzero(d) == 18 and np.allclose(d[d > 0], 1 / 18)
    assert exact.mixing_time(mdp, pi) is None  # periodic with period 18


def test_policy_shape_is_checked():
    mdp = TabularMDP.from_grid("SG")
    with pytest.raises(ValueError, match="pi must have shape"):
        exact.average_reward(mdp, np.ones((3, 5)) / 5)


def test_optimal_average_reward_raises_with_a_certified_bracket_when_it_runs_out_of_iterations():
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    J_star, _ = exact.optimal_average_reward(mdp)
    with pytest.raises(exact.NotConverged, match="did not converge in 3 relative value iterations") as e:
        exact.optimal_average_reward(mdp, max_iter=3)
    assert e.value.gap > 0 and abs(e.value.J - J_star) <= e.value.gap / 2 + 1e-15


def test_the_bias_solve_touches_no_warning_filter_so_threads_do_not_leak_warnings(monkeypatch):
    """`_bias` meets singular systems (a multichain greedy policy) in J* computations, and sessions compute
    J* in threads at once. Warning filters are process-wide: a solve that turned the singular-matrix warning
    into an error inside `catch_warnings` lost that filter whenever another thread left its own
    `catch_warnings`, and the warning reached the server's log (seen with 10 sessions pressing Train; a test
    with racing threads caught it in 2 runs of 3). So: a singular system gives None, with every warning
    shown (none is) and no filter set to "error"."""
    import warnings

    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    idx = np.flatnonzero(mdp.reachable)  # the tables as `optimal_average_reward` passes them
    remap = np.full(mdp.n_states, -1)
    remap[idx] = np.arange(len(idx))
    prob, nxt = mdp.out_prob[idx], remap[mdp.out_next[idx]]
    nxt[prob == 0] = 0
    stay = np.zeros(len(idx), dtype=np.int64)  # every state stays: each one its own closed class
    errors, shown, simplefilter = [], [], warnings.simplefilter

    def spy(action, *args, **kwargs):  # (SciPy's own code may set filters; none may turn warnings into errors)
        if action == "error":
            errors.append(args)
        return simplefilter(action, *args, **kwargs)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        monkeypatch.setattr(warnings, "showwarning", lambda *a, **k: shown.append(a[0]))
        monkeypatch.setattr(warnings, "simplefilter", spy)
        h = exact._bias(prob, nxt, mdp.R[idx], stay)
        monkeypatch.undo()
    assert h is None and shown == [] and errors == []
    # a regular system still solves: the optimal policy's bias satisfies its equation
    J, pol = exact.optimal_average_reward(mdp)
    h = exact._bias(prob, nxt, mdp.R[idx], pol[idx].argmax(axis=1))
    assert h is not None and h[0] == 0.0


def test_gain_range_is_a_single_value_exactly_when_every_policy_earns_the_same():
    import dataclasses

    from mac_core import PRESETS, GridSpec

    lo, hi = exact.gain_range(TabularMDP.from_grid(PRESETS["paper-6x6"]))
    assert hi == pytest.approx(1 / 10) and lo == pytest.approx(0.0, abs=1e-12)  # staying put never reaches G
    for slip1 in (
        GridSpec.from_text("S...\n.#..\n...G", slip=1.0),
        dataclasses.replace(PRESETS["paper-6x6"], slip=1.0),
    ):
        mdp = TabularMDP.from_grid(slip1)
        lo, hi = exact.gain_range(mdp)
        uniform = exact.average_reward(mdp, exact.uniform_policy(mdp))
        assert lo == pytest.approx(uniform, abs=1e-12) and hi == pytest.approx(uniform, abs=1e-12)
    trap = GridSpec.from_text("S.H\n..G")
    lo, hi = exact.gain_range(TabularMDP.from_grid(trap))
    assert lo < 0 < hi  # the worst policy walks into the trap
