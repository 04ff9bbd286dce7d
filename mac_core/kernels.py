"""The learners of `learners.py`, compiled with numba: same maths, same uniforms, same results.

`run_fast(mdp, cfg, phi, state, u, pos, max_samples, max_iters)` has the contract of `learners.run`; a test
runs both on the same uniforms and asserts identical θ, ω, η and counters. What makes it fast (DESIGN §8):
- each state's softmax row and its cumulative sums are cached; after an update only touched rows are
  recomputed;
- the action is chosen branch-free, a = Σ_b [u >= c_b]; outcomes are looked up directly where a cell is
  deterministic (one outcome), inverted from the cumulative outcome row otherwise;
- the MLMC combination is a per-sample weight (0 for the first sample, -1 for the rest of the first half,
  +1 for the second half; 1/N for vanilla), applied in one pass;
- one-hot ("tabular") features take a sparse path: V(s) = ω[s], g and h touch only visited rows;
- ‖ω‖² for the projection is kept incrementally and recomputed exactly near the boundary (so the decision
  and the scale factor are the reference's) and every `_RENORM_EVERY` iterations.
The kernel releases the GIL (`nogil=True`), so runs in threads use both cores.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .estimators import j_max
from .learners import (
    EXPLODE,
    LearnerConfig,
    LearnerState,
    _check_shapes,
    draws_start,
    initial_tables,
    outcome_tables,
    uniforms_needed,
)
from .mdp import TabularMDP

_RENORM_EVERY = 1024
_NEAR = 1.0 - 1e-9  # ‖ω‖² above NEAR·R² is recomputed exactly before the projection decision


@njit(cache=True, nogil=True)
def _refresh_row(theta, pi, cum, s):
    """pi[s], cum[s] from theta[s]: the floating-point order of `learners.policy_row`."""
    n_a = theta.shape[1]
    m = theta[s, 0]
    for b in range(1, n_a):
        if theta[s, b] > m:
            m = theta[s, b]
    total = 0.0
    for b in range(n_a):
        e = math.exp(theta[s, b] - m)
        pi[s, b] = e
        total += e
    c = 0.0
    for b in range(n_a):
        p = pi[s, b] / total
        pi[s, b] = p
        c += p
        cum[s, b] = c


@njit(cache=True, nogil=True)
def _kernel(
    # model
    out_next,
    out_reward,
    out_done,
    cum_out,
    n_out,
    init_states,
    init_cum,
    phi,
    # config
    is_mac,
    variant_paper,
    t_max,
    jm,
    vanilla_n,
    lr_actor,
    lr_critic,
    lr_reward,
    theory,
    adagrad,
    tabular,
    radius,
    nu,
    sigma,
    eps,
    draw_start,
    restart,
    ep_len,
    # state (arrays are updated in place)
    theta,
    omega,
    actor_acc,
    critic_acc,
    visits,
    rollout_counts,
    last_path,
    eta,
    cur,
    t,
    samples,
    h_sq_sum,
    reward_sum,
    last_path_len,
    ep,
    # randomness and budget
    u,
    pos,
    max_samples,
    max_iters,
):
    n_s, n_a = theta.shape
    k = omega.shape[0]
    n_max = (1 << jm) if is_mac else vanilla_n
    need = (1 if draw_start else 0) + (1 if is_mac else 0) + 2 * n_max
    n_init = init_states.shape[0]
    n_u = u.shape[0]

    pi = np.empty((n_s, n_a))
    cum = np.empty((n_s, n_a))
    for s in range(n_s):
        _refresh_row(theta, pi, cum, s)
    det = np.empty((n_s, n_a), dtype=np.bool_)
    for s in range(n_s):
        for a in range(n_a):
            det[s, a] = n_out[s, a] == 1

    ps = np.empty(n_max + 1, dtype=np.int64)
    pa = np.empty(n_max, dtype=np.int64)
    pr = np.empty(n_max)
    touched = np.empty(n_max, dtype=np.int64)  # distinct rows s_i, ascending
    mark = np.zeros(n_s, dtype=np.bool_)
    h = np.zeros((n_s, n_a))  # only touched rows are ever non-zero
    th_new = np.empty((n_max, n_a))
    if tabular:
        g = np.zeros(n_s)
        om_new = np.empty(n_max)
    else:
        g = np.zeros(k)
        om_new = np.empty(k)
    om_old = np.empty(k)

    sq = 0.0
    for j in range(k):
        sq += omega[j] * omega[j]
    r2 = radius * radius
    since_renorm = 0

    status = 0
    done = 0
    while samples < max_samples and done < max_iters and n_u - pos >= need:
        done += 1
        pos0 = pos
        # line 4: the first state (a draw from the initial law on "restart" or after an episode's time-out)
        s = cur
        ep_new = ep
        if draw_start:
            if restart or ep >= ep_len:
                ui = u[pos]
                q = 0
                for z in range(n_init - 1):
                    q += ui >= init_cum[z]
                s = init_states[q]
                ep_new = 0
            pos += 1
        # line 3: level and rollout length
        if is_mac:
            uj = u[pos]
            pos += 1
            J = 1
            while True:
                if variant_paper:
                    c = 1.0 - 2.0 ** (-J)
                elif J < jm:
                    c = (1.0 - 2.0 ** (-J)) / (1.0 - 2.0 ** (-jm))
                else:
                    c = 2.0
                if uj >= c:
                    J += 1
                else:
                    break
            N = (1 << J) if J <= jm else 1
        else:
            N = vanilla_n

        # lines 4-7: rollout, cut where an episode ends
        n = N
        for i in range(N):
            ua = u[pos]
            uo = u[pos + 1]
            pos += 2
            a = 0
            for b in range(n_a - 1):
                a += ua >= cum[s, b]
            o = 0
            if not det[s, a]:
                for q in range(n_out[s, a] - 1):
                    o += uo >= cum_out[s, a, q]
            s2 = out_next[s, a, o]
            rw = out_reward[s, a, o]
            ps[i] = s
            pa[i] = a
            pr[i] = rw
            s = s2
            if ep_len > 0:
                ep_new += 1
                if out_done[ps[i], a, o] or ep_new >= ep_len:
                    n = i + 1
                    if out_done[ps[i], a, o]:
                        ep_new = 0
                    break
        cut = n < N
        N = n
        ps[N] = s
        half = N // 2

        # line 8: weighted per-sample terms
        n_t = 0
        f = 0.0
        for i in range(N):
            if is_mac and cut:
                if N == 1:
                    w = 1.0
                else:  # estimators.cut_mlmc_weights
                    w = (1.0 if i == 0 else 0.0) + 1.0 - (N / half if i < half else 0.0)
            elif is_mac:
                if i == 0:
                    w = 0.0 if N > 1 else 1.0
                elif i < N // 2:
                    w = -1.0
                else:
                    w = 1.0
            else:
                w = 1.0 / N
            si = ps[i]
            sn = ps[i + 1]
            if tabular:
                delta = pr[i] - eta + omega[sn] - omega[si]
            else:
                v1 = 0.0
                v0 = 0.0
                for j in range(k):
                    v1 += phi[sn, j] * omega[j]
                for j in range(k):
                    v0 += phi[si, j] * omega[j]
                delta = pr[i] - eta + v1 - v0
            f += w * (pr[i] - eta)
            cw = w * delta
            if tabular:
                g[si] += cw
            else:
                for j in range(k):
                    g[j] += cw * phi[si, j]
            ai = pa[i]
            for b in range(n_a):
                gl = (1.0 if b == ai else 0.0) - pi[si, b]
                h[si, b] += cw * gl
            if not mark[si]:
                mark[si] = True
                # insertion into the ascending list of touched rows
                q = n_t
                while q > 0 and touched[q - 1] > si:
                    touched[q] = touched[q - 1]
                    q -= 1
                touched[q] = si
                n_t += 1

        # step sizes
        hs = 0.0
        for q in range(n_t):
            si = touched[q]
            for b in range(n_a):
                hs += h[si, b] * h[si, b]
        new_h_sq = h_sq_sum + hs
        if theory:
            gamma = lr_reward * (1.0 + t) ** (-nu)
            beta = lr_critic * (1.0 + t) ** (-nu)
            alpha = lr_actor * (1.0 + t) ** (-sigma) / math.sqrt(new_h_sq) if new_h_sq > 0.0 else 0.0
        else:
            gamma = lr_reward
            beta = lr_critic
            alpha = lr_actor

        # line 9: candidates
        eta_new = eta + gamma * f
        finite = math.isfinite(eta_new)
        for q in range(n_t):
            si = touched[q]
            for b in range(n_a):
                if adagrad:
                    acc = actor_acc[si, b] + h[si, b] * h[si, b]
                    v = theta[si, b] + alpha * h[si, b] / (math.sqrt(acc) + eps)
                else:
                    v = theta[si, b] + alpha * h[si, b]
                th_new[q, b] = v
                finite = finite and math.isfinite(v)
        if tabular:
            for q in range(n_t):
                si = touched[q]
                if adagrad:
                    acc = critic_acc[si] + g[si] * g[si]
                    v = omega[si] + beta * g[si] / (math.sqrt(acc) + eps)
                else:
                    v = omega[si] + beta * g[si]
                om_new[q] = v
                finite = finite and math.isfinite(v)
        else:
            for j in range(k):
                if adagrad:
                    acc = critic_acc[j] + g[j] * g[j]
                    v = omega[j] + beta * g[j] / (math.sqrt(acc) + eps)
                else:
                    v = omega[j] + beta * g[j]
                om_new[j] = v
                finite = finite and math.isfinite(v)

        project = False
        exact = False
        scale = 1.0
        sq_new = sq
        if not finite:
            status = 1
        else:
            # the projection: ‖ω_new‖ (exactly, left to right, when it may be near R)
            if tabular:
                sq_new = sq
                for q in range(n_t):
                    si = touched[q]
                    sq_new += om_new[q] * om_new[q] - omega[si] * omega[si]
                exact = sq_new > _NEAR * r2 or since_renorm >= _RENORM_EVERY
                if exact:
                    for q in range(n_t):
                        om_old[q] = omega[touched[q]]
                        omega[touched[q]] = om_new[q]
                    sq_new = 0.0
                    for j in range(k):
                        sq_new += omega[j] * omega[j]
                    for q in range(n_t):
                        omega[touched[q]] = om_old[q]
            else:
                sq_new = 0.0
                for j in range(k):
                    sq_new += om_new[j] * om_new[j]
                exact = True
            norm = math.sqrt(sq_new)
            project = exact and norm > radius
            if project:
                scale = radius / norm
            # explosion check on the final values
            big = abs(eta_new) > EXPLODE
            for q in range(n_t):
                for b in range(n_a):
                    big = big or abs(th_new[q, b]) > EXPLODE
            if project:
                for j in range(k):
                    if tabular:
                        v = omega[j]
                    else:
                        v = om_new[j]
                    big = big or not math.isfinite(v * scale) or abs(v * scale) > EXPLODE
                if tabular:
                    for q in range(n_t):
                        v = om_new[q] * scale
                        big = big or abs(v) > EXPLODE
            elif tabular:
                for q in range(n_t):
                    big = big or abs(om_new[q]) > EXPLODE
            else:
                for j in range(k):
                    big = big or abs(om_new[j]) > EXPLODE
            if big:
                status = 2

        if status != 0:
            pos = pos0  # the rejected iteration leaves the state and the position as they were
            break

        # commit
        eta = eta_new
        for q in range(n_t):
            si = touched[q]
            for b in range(n_a):
                if adagrad:
                    actor_acc[si, b] = actor_acc[si, b] + h[si, b] * h[si, b]
                theta[si, b] = th_new[q, b]
                h[si, b] = 0.0
            _refresh_row(theta, pi, cum, si)
            mark[si] = False
        if tabular:
            for q in range(n_t):
                si = touched[q]
                if adagrad:
                    critic_acc[si] = critic_acc[si] + g[si] * g[si]
                omega[si] = om_new[q]
                g[si] = 0.0
        else:
            for j in range(k):
                if adagrad:
                    critic_acc[j] = critic_acc[j] + g[j] * g[j]
                omega[j] = om_new[j]
                g[j] = 0.0
        if project:
            for j in range(k):
                omega[j] = omega[j] * scale
        if tabular:
            if project or exact:
                sq = 0.0
                for j in range(k):
                    sq += omega[j] * omega[j]
                since_renorm = 0
            else:
                sq = sq_new
                since_renorm += 1
        h_sq_sum = new_h_sq

        cur = ps[N]
        ep = ep_new
        t += 1
        samples += N
        for i in range(N):
            visits[ps[i]] += 1
            reward_sum += pr[i]
        rollout_counts[N] += 1
        for i in range(N + 1):
            last_path[i] = ps[i]
        last_path_len = N + 1
    return pos, eta, cur, t, samples, h_sq_sum, reward_sum, last_path_len, ep, status


def run_fast(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    u: np.ndarray,
    pos: int,
    max_samples: int,
    max_iters: int,
    tables=None,
) -> int:
    """`learners.run`, compiled: same contract, same results on the same uniforms. Mutates `state`.

    `tables` (optional) is `learners.outcome_tables(mdp)`, to skip recomputing it on every call.
    """
    _check_shapes(mdp, cfg, phi, state)
    if state.status != 0:
        return int(pos)
    cum_out, n_out = outcome_tables(mdp) if tables is None else tables
    init_states, init_cum = initial_tables(mdp)
    u = np.ascontiguousarray(u, dtype=np.float64)
    need = uniforms_needed(cfg)
    if len(u) - pos < need or state.samples >= max_samples or max_iters <= 0:
        return int(pos)
    out = _kernel(
        mdp.out_next,
        mdp.out_reward,
        mdp.out_done,
        cum_out,
        n_out,
        init_states,
        init_cum,
        np.ascontiguousarray(phi, dtype=np.float64),
        cfg.method == "mac",
        cfg.mlmc_variant == "paper",
        int(cfg.t_max),
        j_max(cfg.t_max),
        int(cfg.vanilla_rollout),
        float(cfg.lr_actor),
        float(cfg.lr_critic),
        float(cfg.lr_reward),
        cfg.schedule == "theory",
        cfg.optimizer == "adagrad",
        cfg.features == "tabular",
        float(cfg.critic_radius),
        float(cfg.nu),
        float(cfg.sigma),
        float(cfg.adagrad_eps),
        draws_start(cfg),
        cfg.rollout_start == "restart",
        int(cfg.episode_length),
        state.theta,
        state.omega,
        state.actor_accum,
        state.critic_accum,
        state.visits,
        state.rollout_counts,
        state.last_path,
        float(state.eta),
        int(state.state),
        int(state.t),
        int(state.samples),
        float(state.h_sq_sum),
        float(state.reward_sum),
        int(state.last_path_len),
        int(state.episode_samples),
        u,
        int(pos),
        int(max_samples),
        int(max_iters),
    )
    (
        pos,
        state.eta,
        state.state,
        state.t,
        state.samples,
        state.h_sq_sum,
        state.reward_sum,
        state.last_path_len,
        state.episode_samples,
        status,
    ) = out
    state.status = int(status)
    state.eta, state.h_sq_sum, state.reward_sum = float(state.eta), float(state.h_sq_sum), float(state.reward_sum)
    state.state, state.t, state.samples, state.last_path_len, state.episode_samples = (
        int(state.state),
        int(state.t),
        int(state.samples),
        int(state.last_path_len),
        int(state.episode_samples),
    )
    return int(pos)


def warmup() -> None:
    """Compile (or load from the cache) the kernel for the argument types `run_fast` uses."""
    from .grid import PRESETS
    from .learners import features, init_state

    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    for feat in ("tabular", "coords"):
        cfg = LearnerConfig(features=feat)
        phi = features(mdp, feat)
        st = init_state(mdp, cfg, phi)
        run_fast(mdp, cfg, phi, st, np.full(64, 0.5), 0, 10, 1)
