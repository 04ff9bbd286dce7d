"""The learner of `learners.py`, compiled with numba: same maths, same random stream, same results.

`run_fast(mdp, cfg, phi, state, max_samples, max_iters)` has the contract of `learners.run`; a test runs
both from the same state and asserts identical θ, ω, η, counters and stream. This file imports no readable
code: only the settings (`config.py`), the state (`state.py`) and the model (`mdp.py`) it reads.

The loop of `_kernel` calls one small compiled helper per line of Algorithm 1: `_start` (line 4's first
state), `_level` (line 3), `_rollout` (lines 4-7), `_terms` (line 8), `_candidates` and `_verdict`
(line 9, the projection and the divergence checks), `_commit`. What makes it fast (docs/design.md §8):
- uniforms are drawn inline (`_uniform`: xoshiro256+, the generator of `xoshiro.py`; its state lives in
  `LearnerState.rng`), so nothing is pre-drawn and a call may run any number of iterations;
- each state's softmax row and its cumulative sums are cached; after an update only touched rows are
  recomputed; the action is chosen branch-free, a = Σ_b [u >= c_b]; outcomes are looked up directly where
  a cell is deterministic (one outcome), inverted from the cumulative outcome row otherwise;
- the level is one comparison per level with precomputed thresholds (no powers in the loop);
- the MLMC combination is a per-sample weight (0 for the first sample, -1 for the rest of the first half,
  +1 for the second half; 1/N for vanilla), applied in one pass;
- one-hot ("tabular") features take a sparse path: V(s) = ω[s], g and h touch only visited rows; the
  critic step (`_step`, SGD or AdaGrad) is the same code for the actor and both kinds of critic;
- ‖ω‖² for the projection is kept incrementally and recomputed exactly near the boundary (so the decision
  and the scale factor are the reference's) and every `_RENORM_EVERY` iterations;
- scratch arrays and tables are made once per run (`workspace`) and reused by every call.
The kernel releases the GIL (`nogil=True`), so runs in threads use both cores.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from .config import LearnerConfig
from .mdp import TabularMDP, initial_tables, outcome_tables
from .state import EXPLODE, LearnerState, check_shapes, draws_start, max_rollout_length


@intrinsic
def _borrow(typingctx, arr):
    """A view of `arr` without a reference count (meminfo NULL): the caller keeps `arr` alive. Inside the
    loop numba would otherwise pay an atomic incref/decref for every array handed to a helper."""

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(arr)(context, builder)
        dst.meminfo = context.get_constant_null(types.MemInfoPointer(arr.dtype))
        dst.parent = context.get_constant_null(types.pyobject)
        dst.nitems = src.nitems
        dst.itemsize = src.itemsize
        dst.data = src.data
        dst.shape = src.shape
        dst.strides = src.strides
        return dst._getvalue()

    return arr(arr), codegen


_RENORM_EVERY = 1024
_NEAR = 1.0 - 1e-9  # ‖ω‖² above NEAR·R² is recomputed exactly before the projection decision
_TO_UNIT = 2.0**-53

# integer settings, in `_ints`
_MAC, _JM, _VANILLA_N, _THEORY, _ADAGRAD, _TABULAR, _DRAW_START, _RESTART, _EP_LEN = range(9)
# float settings, in `_floats`
_LR_ACTOR, _LR_CRITIC, _LR_REWARD, _RADIUS, _NU, _SIGMA, _EPS = range(7)
# scalar state, in `fs` (floats) and `ks` (ints)
_ETA, _H_SQ, _REWARD_SUM = range(3)
_CUR, _T, _SAMPLES, _PATH_LEN, _EP, _STATUS = range(6)


@njit(cache=True, nogil=True, inline="always")
def _uniform(rng):
    """The next uniform in [0, 1) of the stream `rng` (4 uint64 words, updated): xoshiro256+."""
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    result = s0 + s3
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    rng[0], rng[1], rng[2], rng[3] = s0, s1, s2, s3
    return np.float64(result >> np.uint64(11)) * _TO_UNIT


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True, inline="always")
def _start(rng, init_states, init_cum, cur, ep, draw_start, restart, ep_len):
    """Line 4 (first half): (s^1_t, episode samples so far); a draw from the initial law on "restart" or
    after an episode's time-out (the uniform is taken whenever the config may restart)."""
    if not draw_start:
        return cur, ep
    ui = _uniform(rng)
    if restart or ep >= ep_len:
        q = 0
        for z in range(init_states.shape[0] - 1):
            q += ui >= init_cum[z]
        return init_states[q], 0
    return cur, ep


@njit(cache=True, nogil=True, inline="always")
def _level(rng, level_cdf, jm):
    """Line 3: the rollout length N = 2^J (or 1 above T_max), J = 1 + #{j : u >= P(J <= j)}."""
    u = _uniform(rng)
    J = 1
    for j in range(level_cdf.shape[0]):
        J += u >= level_cdf[j]
    return (1 << J) if J <= jm else 1


@njit(cache=True, nogil=True, inline="always")
def _rollout(rng, cum, det, n_out, cum_out, out_next, out_reward, out_done, s, N, ep, ep_len, ps, pa, pr):
    """Lines 4-7: up to N steps from s into ps, pa, pr; returns (n, episode samples). With episodes the
    rollout is cut where its episode ends (the goal, a trap, or the time-out)."""
    n_a = cum.shape[1]
    for i in range(N):
        ua = _uniform(rng)
        uo = _uniform(rng)
        a = 0
        for b in range(n_a - 1):
            a += ua >= cum[s, b]
        o = 0
        if not det[s, a]:
            for q in range(n_out[s, a] - 1):
                o += uo >= cum_out[s, a, q]
        ps[i] = s
        pa[i] = a
        pr[i] = out_reward[s, a, o]
        s2 = out_next[s, a, o]
        if ep_len > 0:
            ep += 1
            end = out_done[s, a, o]
            if end or ep >= ep_len:
                ps[i + 1] = s2
                return i + 1, 0 if end else ep
        s = s2
    ps[N] = s
    return N, ep


@njit(cache=True, nogil=True, inline="always")
def _weight(i, N, is_mac, cut):
    """w_i of Σ_i w_i l_i: MLMC (`estimators.mlmc_weights`, `cut_mlmc_weights` for a cut rollout) or 1/N."""
    if not is_mac:
        return 1.0 / N
    if N == 1:
        return 1.0
    half = N // 2
    if cut:
        return (1.0 if i == 0 else 0.0) + 1.0 - (N / half if i < half else 0.0)
    if i == 0:
        return 0.0
    return -1.0 if i < half else 1.0


@njit(cache=True, nogil=True, inline="always")
def _value(phi, omega, s, tabular):
    """V_ω(s) = φ(s)ᵀω (left to right, as `learners.dot`; ω[s] for one-hot features)."""
    if tabular:
        return omega[s]
    v = 0.0
    for j in range(omega.shape[0]):
        v += phi[s, j] * omega[j]
    return v


@njit(cache=True, nogil=True, inline="always")
def _terms(N, cut, is_mac, tabular, eta, omega, phi, pi, ps, pa, pr, g, h, touched, mark):
    """Line 8: f = Σ w_i (r_i - η); g += Σ w_i δ_i φ(s_i); h[s_i] += w_i δ_i (e_{a_i} - π(·|s_i)).
    Returns (f, the number of distinct rows s_i, listed ascending in `touched`)."""
    n_a = pi.shape[1]
    n_t = 0
    f = 0.0
    for i in range(N):
        w = _weight(i, N, is_mac, cut)
        si = ps[i]
        delta = pr[i] - eta + _value(phi, omega, ps[i + 1], tabular) - _value(phi, omega, si, tabular)
        f += w * (pr[i] - eta)
        cw = w * delta
        if tabular:
            g[si] += cw
        else:
            for j in range(g.shape[0]):
                g[j] += cw * phi[si, j]
        ai = pa[i]
        for b in range(n_a):
            gl = (1.0 if b == ai else 0.0) - pi[si, b]
            h[si, b] += cw * gl
        if not mark[si]:
            mark[si] = True
            q = n_t  # insertion into the ascending list of touched rows
            while q > 0 and touched[q - 1] > si:
                touched[q] = touched[q - 1]
                q -= 1
            touched[q] = si
            n_t += 1
    return f, n_t


@njit(cache=True, nogil=True, inline="always")
def _step(x, acc, grad, lr, eps, adagrad):
    """One coordinate's ascent step: x + lr·grad (SGD) or x + lr·grad / (sqrt(acc + grad²) + ε) (AdaGrad)."""
    if adagrad:
        return x + lr * grad / (math.sqrt(acc + grad * grad) + eps)
    return x + lr * grad


@njit(cache=True, nogil=True, inline="always")
def _candidates(
    n_t, touched, crit_idx, n_c, theta, actor_acc, h, alpha, omega, critic_acc, g, beta, eps, adagrad, th_new, om_new
):
    """Line 9 (before the projection): θ' on the touched rows into th_new, ω' on the critic coordinates
    crit_idx[:n_c] into om_new; returns whether all are finite."""
    n_a = theta.shape[1]
    finite = True
    for q in range(n_t):
        si = touched[q]
        for b in range(n_a):
            v = _step(theta[si, b], actor_acc[si, b], h[si, b], alpha, eps, adagrad)
            th_new[q, b] = v
            finite = finite and math.isfinite(v)
    for q in range(n_c):
        j = crit_idx[q]
        v = _step(omega[j], critic_acc[j], g[j], beta, eps, adagrad)
        om_new[q] = v
        finite = finite and math.isfinite(v)
    return finite


@njit(cache=True, nogil=True, inline="always")
def _squared_norm_with(omega, crit_idx, n_c, om_new):
    """‖ω'‖² exactly (left to right over all coordinates), ω' = ω with om_new at crit_idx[:n_c]."""
    k = omega.shape[0]
    if n_c == k:  # every coordinate changes (dense features)
        sq = 0.0
        for j in range(k):
            sq += om_new[j] * om_new[j]
        return sq
    old = np.empty(n_c)
    for q in range(n_c):
        old[q] = omega[crit_idx[q]]
        omega[crit_idx[q]] = om_new[q]
    sq = 0.0
    for j in range(k):
        sq += omega[j] * omega[j]
    for q in range(n_c):
        omega[crit_idx[q]] = old[q]
    return sq


@njit(cache=True, nogil=True, inline="always")
def _verdict(eta_new, n_t, th_new, omega, crit_idx, n_c, om_new, sq, radius, force_exact):
    """The projection Π onto ‖ω‖ <= R and the explosion check on the final values: (exploded, project,
    exact, scale, ‖ω'‖²). ‖ω'‖² is updated from `sq` and recomputed exactly near R (or if forced)."""
    k = omega.shape[0]
    sq_new = sq
    if n_c == k:
        exact = True
    else:
        for q in range(n_c):
            j = crit_idx[q]
            sq_new += om_new[q] * om_new[q] - omega[j] * omega[j]
        exact = sq_new > _NEAR * radius * radius or force_exact
    if exact:
        sq_new = _squared_norm_with(omega, crit_idx, n_c, om_new)
    norm = math.sqrt(sq_new)
    project = exact and norm > radius
    scale = radius / norm if project else 1.0
    big = abs(eta_new) > EXPLODE
    for q in range(n_t):
        for b in range(th_new.shape[1]):
            big = big or abs(th_new[q, b]) > EXPLODE
    if project and n_c < k:  # the untouched coordinates are scaled too
        for j in range(k):
            v = omega[j] * scale
            big = big or not math.isfinite(v) or abs(v) > EXPLODE
    for q in range(n_c):
        v = om_new[q] * scale if project else om_new[q]
        big = big or (project and not math.isfinite(v)) or abs(v) > EXPLODE
    return big, project, exact, scale, sq_new


@njit(cache=True, nogil=True, inline="always")
def _commit(
    n_t,
    touched,
    crit_idx,
    n_c,
    theta,
    actor_acc,
    h,
    th_new,
    pi,
    cum,
    mark,
    omega,
    critic_acc,
    g,
    om_new,
    adagrad,
    project,
    scale,
):
    """Line 9: θ, ω (projected) and the AdaGrad sums take their new values; h, g and marks are reset and the
    cached policy rows of the touched states recomputed."""
    n_a = theta.shape[1]
    for q in range(n_t):
        si = touched[q]
        for b in range(n_a):
            if adagrad:
                actor_acc[si, b] = actor_acc[si, b] + h[si, b] * h[si, b]
            theta[si, b] = th_new[q, b]
            h[si, b] = 0.0
        _refresh_row(theta, pi, cum, si)
        mark[si] = False
    for q in range(n_c):
        j = crit_idx[q]
        if adagrad:
            critic_acc[j] = critic_acc[j] + g[j] * g[j]
        omega[j] = om_new[q]
        g[j] = 0.0
    if project:
        for j in range(omega.shape[0]):
            omega[j] = omega[j] * scale


@njit(cache=True, nogil=True)
def _kernel(model, ints, floats, level_cdf, state, fs, ks, work, max_samples, max_iters):
    """Iterations of Algorithm 1 until the budget or a divergence; the state is updated in place."""
    out_next, out_reward, out_done, cum_out, n_out, det, init_states, init_cum, phi = model
    theta, omega, actor_acc, critic_acc, visits, rollout_counts, last_path, rng = state
    pi, cum, ps, pa, pr, touched, mark, h, g, th_new, om_new, all_k = work
    # borrowed views (no reference counts) for the loop: the caller holds every array for the call
    out_next, out_reward, out_done, cum_out = (
        _borrow(out_next),
        _borrow(out_reward),
        _borrow(out_done),
        _borrow(cum_out),
    )
    n_out, det, init_states, init_cum, phi = (
        _borrow(n_out),
        _borrow(det),
        _borrow(init_states),
        _borrow(init_cum),
        _borrow(phi),
    )
    theta, omega, actor_acc, critic_acc = _borrow(theta), _borrow(omega), _borrow(actor_acc), _borrow(critic_acc)
    visits, rollout_counts, last_path, rng = _borrow(visits), _borrow(rollout_counts), _borrow(last_path), _borrow(rng)
    pi, cum, ps, pa, pr = _borrow(pi), _borrow(cum), _borrow(ps), _borrow(pa), _borrow(pr)
    touched, mark, h, g, th_new = _borrow(touched), _borrow(mark), _borrow(h), _borrow(g), _borrow(th_new)
    om_new, all_k, level_cdf = _borrow(om_new), _borrow(all_k), _borrow(level_cdf)
    is_mac, jm, vanilla_n = ints[_MAC] != 0, ints[_JM], ints[_VANILLA_N]
    theory, adagrad, tabular = ints[_THEORY] != 0, ints[_ADAGRAD] != 0, ints[_TABULAR] != 0
    draw_start, restart, ep_len = ints[_DRAW_START] != 0, ints[_RESTART] != 0, ints[_EP_LEN]
    lr_actor, lr_critic, lr_reward = floats[_LR_ACTOR], floats[_LR_CRITIC], floats[_LR_REWARD]
    radius, nu, sigma, eps = floats[_RADIUS], floats[_NU], floats[_SIGMA], floats[_EPS]
    eta, h_sq_sum, reward_sum = fs[_ETA], fs[_H_SQ], fs[_REWARD_SUM]
    cur, t, samples, ep = ks[_CUR], ks[_T], ks[_SAMPLES], ks[_EP]
    path_len = ks[_PATH_LEN]

    for s in range(theta.shape[0]):  # θ may have been changed between calls: refresh the cache
        _refresh_row(theta, pi, cum, s)
    sq = 0.0
    for j in range(omega.shape[0]):
        sq += omega[j] * omega[j]
    since_renorm = 0
    status = 0
    done = 0
    r0, r1, r2, r3 = rng[0], rng[1], rng[2], rng[3]
    while samples < max_samples and done < max_iters:
        done += 1
        r0, r1, r2, r3 = rng[0], rng[1], rng[2], rng[3]  # where this iteration's uniforms begin
        s, ep_new = _start(rng, init_states, init_cum, cur, ep, draw_start, restart, ep_len)
        N = _level(rng, level_cdf, jm) if is_mac else vanilla_n
        n, ep_new = _rollout(
            rng, cum, det, n_out, cum_out, out_next, out_reward, out_done, s, N, ep_new, ep_len, ps, pa, pr
        )
        cut = n < N
        N = n
        f, n_t = _terms(N, cut, is_mac, tabular, eta, omega, phi, pi, ps, pa, pr, g, h, touched, mark)

        # step sizes
        hs = 0.0
        for q in range(n_t):
            si = touched[q]
            for b in range(theta.shape[1]):
                hs += h[si, b] * h[si, b]
        new_h_sq = h_sq_sum + hs
        if theory:
            gamma = lr_reward * (1.0 + t) ** (-nu)
            beta = lr_critic * (1.0 + t) ** (-nu)
            alpha = lr_actor * (1.0 + t) ** (-sigma) / math.sqrt(new_h_sq) if new_h_sq > 0.0 else 0.0
        else:
            gamma, beta, alpha = lr_reward, lr_critic, lr_actor

        # line 9: candidates, then the projection and the checks; a rejected iteration changes nothing
        eta_new = eta + gamma * f
        crit_idx, n_c = (touched, n_t) if tabular else (all_k, all_k.shape[0])
        finite = _candidates(
            n_t,
            touched,
            crit_idx,
            n_c,
            theta,
            actor_acc,
            h,
            alpha,
            omega,
            critic_acc,
            g,
            beta,
            eps,
            adagrad,
            th_new,
            om_new,
        )
        if not (finite and math.isfinite(eta_new)):
            status = 1
            break
        big, project, exact, scale, sq_new = _verdict(
            eta_new, n_t, th_new, omega, crit_idx, n_c, om_new, sq, radius, since_renorm >= _RENORM_EVERY
        )
        if big:
            status = 2
            break
        _commit(
            n_t,
            touched,
            crit_idx,
            n_c,
            theta,
            actor_acc,
            h,
            th_new,
            pi,
            cum,
            mark,
            omega,
            critic_acc,
            g,
            om_new,
            adagrad,
            project,
            scale,
        )
        eta = eta_new
        if project or (exact and n_c < omega.shape[0]):
            sq = 0.0
            for j in range(omega.shape[0]):
                sq += omega[j] * omega[j]
            since_renorm = 0
        else:
            sq = sq_new
            since_renorm += 1
        h_sq_sum = new_h_sq

        # bookkeeping: the next rollout starts where this one ended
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
        path_len = N + 1

    if status != 0:  # the rejected iteration leaves the stream where it began, and no scratch behind
        rng[0], rng[1], rng[2], rng[3] = r0, r1, r2, r3
        for q in range(touched.shape[0]):
            mark[touched[q]] = False
        h[:] = 0.0
        g[:] = 0.0
    fs[_ETA], fs[_H_SQ], fs[_REWARD_SUM] = eta, h_sq_sum, reward_sum
    ks[_CUR], ks[_T], ks[_SAMPLES], ks[_EP], ks[_PATH_LEN], ks[_STATUS] = cur, t, samples, ep, path_len, status


def workspace(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray) -> tuple:
    """Everything `run_fast` needs besides the state, made once per (MDP, config, features): the model
    tables, the settings as arrays, and scratch space."""
    cum_out, n_out = outcome_tables(mdp)
    init_states, init_cum = initial_tables(mdp)
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    model = (mdp.out_next, mdp.out_reward, mdp.out_done, cum_out, n_out, n_out == 1, init_states, init_cum, phi)
    jm = int(cfg.t_max).bit_length() - 1
    paper = cfg.mlmc_variant == "paper"
    # P(J <= j) for j = 1..j_max, as `estimators.level_cdf` (2.0: the last level of "reference-code" is certain)
    level_cdf = np.array(
        [1.0 - 2.0**-j if paper else ((1.0 - 2.0**-j) / (1.0 - 2.0**-jm) if j < jm else 2.0) for j in range(1, jm + 1)]
    )
    ints = np.array(
        [
            cfg.method == "mac",
            jm,
            cfg.rollout,
            cfg.schedule == "theory",
            cfg.adagrad,
            cfg.features == "tabular",
            draws_start(cfg),
            cfg.rollout_start == "restart",
            cfg.episode_length,
        ],
        dtype=np.int64,
    )
    floats = np.array([*cfg.step_sizes, cfg.critic_radius, cfg.nu, cfg.sigma, cfg.adagrad_eps], dtype=np.float64)
    n_s, n_a, k = mdp.n_states, mdp.n_actions, phi.shape[1]
    n_max = max_rollout_length(cfg)
    work = (
        np.empty((n_s, n_a)),  # π, cached
        np.empty((n_s, n_a)),  # cumulative π, cached
        np.empty(n_max + 1, dtype=np.int64),  # s_1..s_{N+1}
        np.empty(n_max, dtype=np.int64),  # a_i
        np.empty(n_max),  # r_i
        np.zeros(n_max, dtype=np.int64),  # distinct rows s_i, ascending
        np.zeros(n_s, dtype=np.bool_),  # which rows are in `touched`
        np.zeros((n_s, n_a)),  # h: only touched rows are ever non-zero
        np.zeros(k),  # g
        np.empty((n_max, n_a)),  # θ' on the touched rows
        np.empty(max(n_max, k)),  # ω' on the critic coordinates that change
        np.arange(k, dtype=np.int64),  # every critic coordinate (dense features)
    )
    return model, ints, floats, level_cdf, work


def run_fast(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    max_samples: int,
    max_iters: int,
    work: tuple | None = None,
) -> int:
    """`learners.run`, compiled: same contract (uniforms from `state.rng`), same results. Mutates `state`;
    returns the number of iterations done. `work` (optional) is `workspace(mdp, cfg, phi)`, reused."""
    check_shapes(mdp, cfg, phi, state)
    if state.status != 0 or state.samples >= max_samples or max_iters <= 0:
        return 0
    model, ints, floats, level_cdf, scratch = workspace(mdp, cfg, phi) if work is None else work
    arrays = (
        state.theta,
        state.omega,
        state.actor_accum,
        state.critic_accum,
        state.visits,
        state.rollout_counts,
        state.last_path,
        state.rng,
    )
    fs = np.array([state.eta, state.h_sq_sum, state.reward_sum], dtype=np.float64)
    ks = np.array([state.state, state.t, state.samples, state.last_path_len, state.episode_samples, 0], dtype=np.int64)
    t0 = state.t
    _kernel(model, ints, floats, level_cdf, arrays, fs, ks, scratch, int(max_samples), int(max_iters))
    state.eta, state.h_sq_sum, state.reward_sum = (float(x) for x in fs)
    state.state, state.t, state.samples, state.last_path_len, state.episode_samples, state.status = (int(x) for x in ks)
    return state.t - t0


def warmup() -> None:
    """Compile (or load from the cache) the kernel for the argument types `run_fast` uses."""
    from .grid import PRESETS
    from .state import features, init_state

    mdp = TabularMDP.from_grid(PRESETS["paper-6x6"])
    for feat in ("tabular", "coords"):
        cfg = LearnerConfig(features=feat)
        phi = features(mdp, feat)
        run_fast(mdp, cfg, phi, init_state(mdp, cfg, phi), 10, 1)
