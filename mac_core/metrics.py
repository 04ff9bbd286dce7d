"""The exact metrics a Trainer records, compiled: J(θ), ‖∇J(θ)‖, the critic error and τ_mix(θ).

`exact.py` is the readable ground truth; this module computes the same numbers (to ~1e-10, tested) in
numba with the GIL released. Recording happens hundreds of times per run while the page is being
redrawn; in Python it held the GIL for about as long as the kernel ran, and starved the web server.
Where the fast path does not apply (chains with several closed classes, big grids for τ_mix) the
functions of `exact.py` are called instead.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import exact
from .mdp import TabularMDP

MIX_FAST_MAX_STATES = 400
"""Above this many reachable states τ_mix is left to `exact.mixing_time` (float32 products)."""


@njit(cache=True, nogil=True)
def _flush(M):
    """Zero entries below 1e-30 (subnormals make products slow; see `exact._flush`)."""
    flat = M.ravel()
    for i in range(flat.size):
        if flat[i] < 1e-30:
            flat[i] = 0.0
    return M


@njit(cache=True, nogil=True)
def _metrics(P, R, reach, theta, phi, omega):
    """(ok, J, ‖∇J‖, critic error, P_π restricted, d restricted) — the maths of `exact.diagnose`."""
    n_s, n_a = theta.shape
    n = reach.size
    pi = np.empty((n_s, n_a))
    for s in range(n_s):
        m = theta[s, 0]
        for a in range(1, n_a):
            m = max(m, theta[s, a])
        tot = 0.0
        for a in range(n_a):
            pi[s, a] = math.exp(theta[s, a] - m)
            tot += pi[s, a]
        for a in range(n_a):
            pi[s, a] /= tot
    Pr = np.zeros((n, n))
    r = np.zeros(n)
    for i in range(n):
        s = reach[i]
        for a in range(n_a):
            w = pi[s, a]
            r[i] += w * R[s, a]
            for j in range(n):
                Pr[i, j] += w * P[s, a, reach[j]]
    # stationary law: (I − Pᵀ) d = 0 with the last equation replaced by Σ d = 1
    M = np.eye(n) - Pr.T
    M[n - 1, :] = 1.0
    rhs = np.zeros(n)
    rhs[n - 1] = 1.0
    d = np.linalg.solve(M, rhs)
    resid = np.abs(Pr.T @ d - d).max()
    ok = np.all(np.isfinite(d)) and resid <= 1e-8 and d.min() >= -1e-8
    d = np.maximum(d, 0.0)
    d /= d.sum()
    J = d @ r
    # differential values: (I − P + 1dᵀ) V = r − J
    Z = np.eye(n) - Pr
    for i in range(n):
        Z[i, :] += d
    v = np.linalg.solve(Z, r - J)
    V = np.zeros(n_s)
    for i in range(n):
        V[reach[i]] = v[i]
    g2 = 0.0
    for i in range(n):
        s = reach[i]
        for a in range(n_a):
            q = R[s, a] - J
            for j in range(n):
                q += P[s, a, reach[j]] * v[j]
            g = d[i] * pi[s, a] * (q - v[i])
            g2 += g * g
    e = phi @ omega - V
    dfull = np.zeros(n_s)
    for i in range(n):
        dfull[reach[i]] = d[i]
    e -= dfull @ e
    crit = math.sqrt(dfull @ (e * e))
    return ok, J, math.sqrt(g2), crit, Pr, d


@njit(cache=True, nogil=True)
def _mixing(P, d, eps, cap):
    """`exact.mixing_time` in float64: squaring brackets τ, a binary search over the powers finishes it.
    Returns -1 when not mixed by `cap`."""
    n = d.size

    def worst(X):
        w = 0.0
        for i in range(X.shape[0]):
            t = 0.0
            for j in range(n):
                t += abs(X[i, j] - d[j])
            w = max(w, 0.5 * t)
        return w

    def rows_above(X):
        keep = np.zeros(X.shape[0], dtype=np.bool_)
        for i in range(X.shape[0]):
            t = 0.0
            for j in range(n):
                t += abs(X[i, j] - d[j])
            keep[i] = 0.5 * t > eps
        return X[keep]

    if worst(np.eye(n)) <= eps:
        return 0
    if worst(P) <= eps:
        return 1
    powers = [P.copy()]
    while True:
        if 2 ** (len(powers) - 1) >= cap:
            return -1
        nxt = _flush(powers[-1] @ powers[-1])
        powers.append(nxt)
        if worst(nxt) <= eps:
            break
    k = len(powers) - 1
    lo = 2 ** (k - 1)
    X = rows_above(powers[k - 1])
    for j in range(k - 2, -1, -1):
        cand = _flush(np.ascontiguousarray(X) @ powers[j])
        if worst(cand) > eps:
            lo += 2**j
            X = rows_above(cand)
    tau = lo + 1
    return tau if tau <= cap else -1


def record_metrics(
    mdp: TabularMDP, theta: np.ndarray, phi: np.ndarray, omega: np.ndarray, with_tau: bool, cap: int
) -> tuple[float, float, float, float | None]:
    """(J, ‖∇J‖, critic error, τ_mix or None) of the softmax policy θ with critic ω; τ only if asked
    (math.inf when not mixed by `cap`)."""
    reach = np.flatnonzero(mdp.reachable)
    fast = exact._irreducible(mdp)
    if fast:
        ok, J, g, crit, Pr, d = _metrics(mdp.P, mdp.R, reach, theta, phi, omega)
        fast = ok
    if not fast:
        diag = exact.diagnose(mdp, theta)
        pi = exact.softmax(theta)
        J, g = diag.J, diag.grad_norm
        crit = exact.critic_error(mdp, pi, phi, omega, V=diag.V, d=diag.d)
    tau = None
    if with_tau:
        if fast and len(reach) <= MIX_FAST_MAX_STATES:
            t = _mixing(Pr, d, 0.25, cap)
        else:
            t = exact.mixing_time(mdp, exact.softmax(theta), cap=cap)
            t = -1 if t is None else t
        tau = math.inf if t < 0 else float(t)
    return float(J), float(g), float(crit), tau
