"""The recorded metrics by two dense solves (S³): the reference the sparse recorder is tested against.

Not part of the package: the Trainer records with `mac_core.truth.recorder`; this reads the dense
P[S, A, S'] and is kept for the agreement tests only.
"""

import math

import numpy as np
from numba import njit

from mac_core.truth.recorder import _softmax_rows


@njit(cache=True, nogil=True)
def _dense_metrics(P, R, reach, theta, phi, omega):
    """(ok, J, ‖∇J‖, critic error, P_π restricted, d restricted) by two dense solves."""
    n_s, n_a = theta.shape
    n = reach.size
    pi = _softmax_rows(theta, np.arange(n_s))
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


def dense_record_metrics(mdp, theta, phi, omega) -> tuple[float, float, float] | None:
    """(J, ‖∇J‖, critic error) by two dense solves (None where it cannot solve)."""
    reach = np.flatnonzero(mdp.reachable)
    try:
        phi = np.ascontiguousarray(phi, dtype=np.float64)  # one-hot features held as a dense np.eye
        ok, J, g, crit, _, _ = _dense_metrics(mdp.P, mdp.R, reach, theta, phi, omega)
    except Exception:  # numba's solve raises on a singular matrix
        return None
    return (float(J), float(g), float(crit)) if ok else None
