"""The compiled recording metrics agree with the readable ground truth of exact.py."""

import math

import numpy as np
import pytest
from dense_recorder import dense_record_metrics

from mac_core import PRESETS, GridSpec, TabularMDP
from mac_core.experiments import mixing
from mac_core.model.features import features
from mac_core.truth import exact, sparse_lu
from mac_core.truth import recorder as metrics

GRIDS = ["paper-6x6", "paper-10x10", "maze", "bottleneck", "four-rooms", "frozenlake-8x8"]


@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("kind", ["tabular", "coords"])
def test_record_metrics_equal_exact(name, kind):
    mdp = TabularMDP.from_grid(PRESETS[name])
    phi = features(mdp, kind)
    rng = np.random.default_rng(7)
    rec = metrics.Recorder(mdp, phi)  # one recorder for every θ: nothing of one record leaks into the next
    for scale in (0.0, 1.0, 3.0):
        theta = scale * rng.normal(size=(mdp.n_states, mdp.n_actions))
        omega = rng.normal(size=phi.shape[1])
        J, g, crit, tau = rec(theta, omega, True, 10_000)
        diag = exact.diagnose(mdp, theta)
        pi = exact.softmax(theta)
        assert J == pytest.approx(diag.J, rel=1e-9, abs=1e-14)
        assert g == pytest.approx(diag.grad_norm, rel=1e-8, abs=1e-14)
        assert crit == pytest.approx(exact.critic_error(mdp, pi, phi, omega), rel=1e-8, abs=1e-12)
        expected = exact.mixing_time(mdp, pi, cap=10_000)
        assert tau == (math.inf if expected is None else expected)
    assert rec.fallbacks == 0  # full-support policies: one closed class, all on the fast path


def test_sharpened_policy_mixing_time_and_no_tau_unless_asked():
    mdp = TabularMDP.from_grid(PRESETS["paper-10x10"])
    phi = features(mdp, "tabular")
    theta = mixing.sharpened_logits(mdp, 6.0)
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), True, 10_000)[3] == 846
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), True, 500)[3] == math.inf
    assert metrics.record_metrics(mdp, theta, phi, np.zeros(100), False, 10_000)[3] is None


def test_walled_in_pocket_and_slip_fall_back_or_agree():
    spec = GridSpec.from_text("S.#.\n..#.\n...G\n####\n.#..", slip=0.2)
    mdp = TabularMDP.from_grid(spec)
    phi = features(mdp, "tabular")
    theta = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions))
    J, g, crit, tau = metrics.record_metrics(mdp, theta, phi, np.ones(mdp.n_states), True, 10_000)
    assert J == pytest.approx(exact.average_reward(mdp, exact.softmax(theta)), rel=1e-9)
    assert g == pytest.approx(np.linalg.norm(exact.policy_gradient(mdp, theta)), rel=1e-8)
    assert tau == exact.mixing_time(mdp, exact.softmax(theta))


# -- the sparse recorder: several closed classes, deterministic policies, closed forms, the dense path ------
def _exact_triple(mdp, theta, phi, omega):
    diag = exact.diagnose(mdp, theta)
    crit = exact.critic_error(mdp, exact.softmax(theta), phi, omega, V=diag.V, d=diag.d)
    return diag.J, diag.grad_norm, crit


def _deterministic(mdp, actions, big=800.0):
    """Logits whose softmax is exactly one-hot (exp(-800) underflows to 0) on `actions`."""
    theta = np.zeros((mdp.n_states, mdp.n_actions))
    theta[np.arange(mdp.n_states), actions] = big
    return theta


@pytest.mark.parametrize("name", ["paper-6x6", "maze", "four-rooms", "frozenlake-8x8"])
@pytest.mark.parametrize("kind", ["tabular", "coords"])
def test_recorded_metrics_equal_exact_for_deterministic_and_several_class_policies(name, kind):
    mdp = TabularMDP.from_grid(PRESETS[name])
    phi = features(mdp, kind)
    rec = metrics.Recorder(mdp, phi)
    rng = np.random.default_rng(3)
    omega = rng.normal(size=phi.shape[1])
    _, optimal = exact.optimal_average_reward(mdp)
    cases = {
        "stay everywhere (every state its own closed class)": _deterministic(mdp, np.zeros(mdp.n_states, int)),
        "optimal deterministic policy (one closed class, the rest transient)": _deterministic(
            mdp, optimal.argmax(axis=1)
        ),
        "random deterministic policy": _deterministic(mdp, rng.integers(0, mdp.n_actions, mdp.n_states)),
        "half the states stay, the others random": _deterministic(
            mdp, np.where(rng.random(mdp.n_states) < 0.5, 0, rng.integers(0, mdp.n_actions, mdp.n_states))
        ),
    }
    for label, theta in cases.items():
        got = rec(theta, omega, True, 10_000)
        J, g, crit = _exact_triple(mdp, theta, phi, omega)
        assert all(np.isfinite(got[:3])), label
        assert got[0] == pytest.approx(J, rel=1e-9, abs=1e-14), label
        assert got[1] == pytest.approx(g, rel=1e-8, abs=1e-12), label
        assert got[2] == pytest.approx(crit, rel=1e-8, abs=1e-12), label
        tau = exact.mixing_time(mdp, exact.softmax(theta), cap=10_000)
        assert got[3] == (math.inf if tau is None else tau), label
    stay = cases["stay everywhere (every state its own closed class)"]
    assert rec(stay, omega, False, 0)[0] == 0.0  # θ[:, 0] = 800 stays at S forever, J = 0


def test_several_closed_classes_go_to_exact_and_one_closed_class_stays_on_the_fast_path():
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    rec = metrics.Recorder(mdp, features(mdp, "tabular"))
    omega = np.zeros(mdp.n_states)
    rec(_deterministic(mdp, np.zeros(mdp.n_states, int)), omega, False, 0)
    assert rec.fallbacks == 1
    _, optimal = exact.optimal_average_reward(mdp)
    rec(_deterministic(mdp, optimal.argmax(axis=1)), omega, False, 0)
    rec(np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions)), omega, False, 0)
    assert rec.fallbacks == 1


def test_recorder_on_a_two_state_chain_matches_the_closed_forms():
    """P = [[1-a, a], [b, 1-b]], r = (1, 0): d = (b, a)/(a+b), J = b/(a+b), V = (a, -b)/(a+b)², ∇J = 0 (one
    action), critic error of ω = 0: ‖V‖_d = √(ab)/(a+b)², of ω = V + 5: 0."""
    a, b = 0.3, 0.05
    P = np.array([[1 - a, a], [b, 1 - b]])
    mdp = TabularMDP(P[:, None, :], np.array([[1.0], [0.0]]), [1.0, 0.0])
    phi = np.eye(2)
    rec = metrics.Recorder(mdp, phi)
    V = np.array([a, -b]) / (a + b) ** 2
    J, g, crit, _ = rec(np.zeros((2, 1)), np.zeros(2), False, 0)
    assert J == pytest.approx(b / (a + b), rel=1e-14)
    assert g == pytest.approx(0.0, abs=1e-15)
    assert crit == pytest.approx(np.sqrt(a * b) / (a + b) ** 2, rel=1e-12)
    assert rec(np.zeros((2, 1)), V + 5.0, False, 0)[2] == pytest.approx(0.0, abs=1e-12)
    assert rec.fallbacks == 0


def test_recorded_gradient_norm_matches_finite_differences_of_the_recorded_J():
    mdp = TabularMDP.from_grid(GridSpec.from_text("S...\n.#~.\n..H.\n...G", slip=0.2, stick=0.5))
    assert mdp.out_prob.shape[2] > 1  # slip and a sticky cell: several outcomes per (s, a)
    rec = metrics.Recorder(mdp, features(mdp, "coords"))
    theta = np.random.default_rng(5).normal(size=(mdp.n_states, mdp.n_actions))
    omega = np.zeros(3)
    h = 1e-5
    grad = np.zeros_like(theta)
    for s in range(mdp.n_states):
        for a in range(mdp.n_actions):
            tp, tm = theta.copy(), theta.copy()
            tp[s, a] += h
            tm[s, a] -= h
            grad[s, a] = (rec(tp, omega, False, 0)[0] - rec(tm, omega, False, 0)[0]) / (2 * h)
    assert rec(theta, omega, False, 0)[1] == pytest.approx(np.linalg.norm(grad), rel=1e-6)


@pytest.mark.parametrize("name", ["paper-10x10", "bottleneck", "two-rooms"])
def test_sparse_recorder_agrees_with_the_dense_one(name):
    mdp = TabularMDP.from_grid(PRESETS[name])
    phi = features(mdp, "tabular")
    rec = metrics.Recorder(mdp, phi)
    rng = np.random.default_rng(11)
    # (at scale 4 bottleneck's chain has d down to 1e-12 and the two disagree with exact.py and each other
    # at 2e-8: conditioning, not a mistake; the agreement asked here is to ~1e-10)
    for scale in (0.5, 2.0):
        theta = scale * rng.normal(size=(mdp.n_states, mdp.n_actions))
        omega = rng.normal(size=mdp.n_states)
        new = rec(theta, omega, False, 0)[:3]
        old = dense_record_metrics(mdp, theta, phi, omega)
        np.testing.assert_allclose(new, old, rtol=1e-8, atol=1e-13)
    assert rec.fallbacks == 0


def test_a_big_grid_records_sparse_and_leaves_tau_out():
    from mac_core.model.grid import empty_grid

    mdp = TabularMDP.from_grid(empty_grid(40))
    rec = metrics.Recorder(mdp, features(mdp, "coords"))
    J, g, crit, tau = rec(np.zeros((mdp.n_states, mdp.n_actions)), np.zeros(3), True, 10_000)
    assert math.isnan(tau) and rec.fallbacks == 0 and mdp._P is None
    # the uniform random walk on an open grid from the corner: compare with the dense ground truth once
    assert J == pytest.approx(exact.average_reward(mdp, exact.uniform_policy(mdp)), rel=1e-9)


def test_closed_class_finds_the_only_closed_class_or_reports_several():
    def csr(edges, n):
        rows = [[j for i, j in edges if i == s] for s in range(n)]
        indptr = np.cumsum([0] + [len(r) for r in rows])
        indices = np.asarray([j for r in rows for j in sorted(r)], dtype=np.int64)
        return np.asarray(indptr, dtype=np.int64), indices, np.ones(len(indices))

    # 0 → 1 ⇄ 2, 3 → 2: one closed class {1, 2}; 0 and 3 are transient
    assert metrics._closed_class(*csr([(0, 1), (1, 2), (2, 1), (3, 2)], 4)) in (1, 2)
    # 0 → 1 (absorbing), 0 → 2 (absorbing): two closed classes
    assert metrics._closed_class(*csr([(0, 1), (0, 2), (1, 1), (2, 2)], 3)) == -1
    # a cycle through every state: the whole chain is the class
    assert metrics._closed_class(*csr([(0, 1), (1, 2), (2, 0)], 3)) in (0, 1, 2)
    # {0, 1} closed, {2, 3} closed, 4 feeds both
    assert metrics._closed_class(*csr([(0, 1), (1, 0), (2, 3), (3, 2), (4, 0), (4, 2)], 5)) == -1


def test_closed_class_ignores_entries_with_zero_probability():
    """The pattern holds every action's edges; a policy's chain is only its positive entries."""
    ptr = np.array([0, 2, 3], dtype=np.int64)
    idx = np.array([0, 1, 1], dtype=np.int64)
    # 0 → 0 and 1 → 1 (absorbing each), 0 → 1 in the pattern but with probability 0: two closed classes
    assert metrics._closed_class(ptr, idx, np.array([1.0, 0.0, 1.0])) == -1
    assert metrics._closed_class(ptr, idx, np.array([0.5, 0.5, 1.0])) == 1


# -- the compiled sparse LU with a fixed pattern (sparse_lu.symbolic, lu_factor, lu_solve*) ---------------------------------------------
def _m_matrix(rng, n, density):
    """A random nonsingular M-matrix I − 0.9·P (P row-stochastic on a random unsymmetric pattern)."""
    mask = rng.random((n, n)) < density
    P = np.where(mask, rng.random((n, n)), 0.0)
    P[np.arange(n), rng.integers(0, n, n)] += 0.1  # every row has an entry
    P /= P.sum(axis=1, keepdims=True)
    return np.eye(n) - 0.9 * P


def _lu_no_pivoting(M):
    A = M.copy()
    for j in range(len(A)):
        A[j + 1 :, j] /= A[j, j]
        A[j + 1 :, j + 1 :] -= np.outer(A[j + 1 :, j], A[j, j + 1 :])
    return A


@pytest.mark.parametrize("n, density", [(1, 1.0), (2, 0.5), (12, 0.15), (40, 0.06), (40, 0.3)])
def test_sparse_lu_holds_the_fill_and_solves_both_ways(n, density):
    rng = np.random.default_rng(n)
    M = _m_matrix(rng, n, density)
    rows, cols = np.nonzero(M)
    ptr = np.searchsorted(rows, np.arange(n + 1)).astype(np.int64)
    f_ptr, f_idx, diag = sparse_lu.symbolic(ptr, cols.astype(np.int64))
    in_pattern = np.zeros((n, n), dtype=bool)
    in_pattern[np.repeat(np.arange(n), np.diff(f_ptr)), f_idx] = True
    assert all(f_idx[diag[i]] == i for i in range(n))
    assert np.all(in_pattern[np.abs(_lu_no_pivoting(M)) > 1e-300])  # every fill-in has a slot
    vals = M[np.repeat(np.arange(n), np.diff(f_ptr)), f_idx].copy()
    assert sparse_lu.lu_factor(f_ptr, f_idx, diag, vals)
    b = rng.normal(size=n)
    np.testing.assert_allclose(
        sparse_lu.lu_solve(f_ptr, f_idx, diag, vals, b.copy()), np.linalg.solve(M, b), rtol=1e-11
    )
    np.testing.assert_allclose(
        sparse_lu.lu_solve_transposed(f_ptr, f_idx, diag, vals, b.copy()), np.linalg.solve(M.T, b), rtol=1e-11
    )


def test_sparse_lu_reports_a_zero_pivot():
    ptr, idx = np.array([0, 2, 4], dtype=np.int64), np.array([0, 1, 0, 1], dtype=np.int64)
    f_ptr, f_idx, diag = sparse_lu.symbolic(ptr, idx)
    assert not sparse_lu.lu_factor(f_ptr, f_idx, diag, np.array([1.0, -1.0, -1.0, 1.0]))  # I − [[0, 1], [1, 0]]


def test_a_failed_fast_path_falls_back_to_exact(monkeypatch):
    """Whatever `_record` cannot finish (status 2: a pivot or a check failed) exact.py computes."""
    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    phi = features(mdp, "tabular")
    rec = metrics.Recorder(mdp, phi)
    theta = np.random.default_rng(2).normal(size=(mdp.n_states, mdp.n_actions))
    omega = np.ones(mdp.n_states)
    fast = rec(theta, omega, True, 10_000)
    monkeypatch.setattr(metrics, "_record", lambda *a: (2, 0.0, 0.0, 0.0, None, None))
    assert rec(theta, omega, True, 10_000) == pytest.approx(fast, rel=1e-9) and rec.fallbacks == 1


def test_the_recorder_names_the_sparse_lu_it_was_compiled_with():
    """numba's cache of recorder.py does not see a change in sparse_lu.py, whose compiled functions it calls:
    recorder.py holds that file's hash, so a change there fails here until recorder.py (and so numba's cache
    key for it) changes too."""
    import hashlib
    import pathlib

    from mac_core.truth import recorder, sparse_lu

    digest = hashlib.sha256(pathlib.Path(sparse_lu.__file__).read_bytes()).hexdigest()
    assert recorder.SPARSE_LU_SHA256 == digest, "sparse_lu.py changed: put its new sha256 in recorder.py"
