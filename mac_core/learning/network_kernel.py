"""The learner of `network_learner.py` (the authors' networks, features "mlp"), compiled with numba.

`run_fast(mdp, cfg, X, state, max_samples, max_iters, work, stops, snaps)` has the contract of
`network_learner.run` and of `kernels.run_fast` (snapshots at record points included); a test runs it and the
readable learner from the same state and asserts identical θ, ω, η, counters and stream, bit for bit: both
sum in the same fixed order (`network.layer`, `network_learner.backprop`). This file imports no readable
code: the settings (`config.py`), the state (`learner_state.py`), the model (`mdp.py`) and the tabular
kernel's snapshot type.

What makes it fast (a network step costs ~10,000 multiply-adds per state, against a handful for a table):
- θ and ω are fixed during an iteration, so a state's forward pass (the actor's softmax row and its
  cumulative sums, the critic's value, both networks' hidden ReLU outputs) is computed once per iteration,
  when the rollout first reaches it (`_forward_state`, stamped with the iteration);
- line 8's Σ_i w_i δ_i ∇_θ log π(a_i|s_i) is linear in the output gradients, so the samples' output
  gradients w_i δ_i (e_{a_i} − π(·|s_i)) (and w_i δ_i for the critic) are summed per state first and
  backprop runs once per distinct state of the rollout, not once per sample (`_backward_state`); ReLU units
  that are off at a state are skipped there;
- weights are stored (inputs, units), so a layer adds whole contiguous rows (b + Σ_k x_k W[k]), and backprop's
  rank-one updates and its back-propagated sums run over independent lanes: LLVM vectorises them without
  reordering any sum (no fast-math on them), which keeps the kernel bit for bit equal to the readable learner;
- line 9 computes the candidates elementwise (no zero-division check, so AdaGrad's sqrt and division
  vectorise: ×3.5), counts the bad ones as integers, sums ‖ω‖² exactly (left to right, as the readable
  learner) only when a reordered estimate is not clearly inside the ball, then commits; a rejected step
  leaves the state as it was.
The kernel releases the GIL (`nogil=True`). It also reads the flat parameters' layout from
`mac_core/model/network.py` (model code, not learner code).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mac_core.model.mdp import TabularMDP, initial_tables, outcome_tables

from .config import LearnerConfig
from .kernels import Snapshots, snapshots
from .learner_state import EXPLODE, LearnerState, check_shapes, draws_start, max_rollout_length

_TO_UNIT = 2.0**-53
_NEAR = 1.0 - 1e-9
"""‖ω‖² estimated above NEAR·R² is summed exactly before the projection decision (as `kernels._NEAR`)."""


class NetWork(NamedTuple):
    """Everything `run_fast` needs besides the state: tables, settings, scratch (`workspace`)."""

    tables: tuple
    """(out_next, out_reward, out_done, cum_out, n_out, deterministic, init_states, init_cum, X)."""
    settings: tuple
    """(is_mac, jm, vanilla_n, theory, adagrad, draw_start, restart, ep_len, lr_actor, lr_critic, lr_reward,
    radius, nu, sigma, eps, level_cdf)."""
    scratch: tuple
    """Per-state caches, the rollout, the per-state output gradients, the flat gradients and candidates."""
    sizes: tuple
    """(n_in, h1, h2, n_actions)."""


@njit(cache=True, nogil=True, inline="always")
def _uniform(rng):
    """xoshiro256+ (as `xoshiro.py` and `kernels._uniform`): (uniform in [0, 1), next state)."""
    s0, s1, s2, s3 = rng
    result = s0 + s3
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    return np.float64(result >> np.uint64(11)) * _TO_UNIT, (s0, s1, s2, s3)


@njit(cache=True, nogil=True)
def _layer(W, b, x, z, relu):
    """z = b + Σ_k x[k] W[k] (k ascending: `network.layer`'s order), then relu(z) if `relu`: each row of W is
    added to all of z at once, which vectorises without reordering any sum."""
    n = z.shape[0]
    for i in range(n):
        z[i] = b[i]
    for k in range(W.shape[0]):
        xk = x[k]
        for i in range(n):
            z[i] += W[k, i] * xk
    if relu:
        for i in range(n):
            z[i] = z[i] if z[i] > 0.0 else 0.0


@njit(cache=True, nogil=True)
def _forward_state(s, X, actor, critic, cache, logit):
    """The forward pass of both networks at state s into the caches: z1, z2 of each, π(·|s) (the softmax
    of `learners.policy_row`: max, exp, one reciprocal, products), its cumulative sums, V(s)."""
    W1, b1, W2, b2, W3, b3 = actor
    C1, c1, C2, c2, C3, c3 = critic
    za1, za2, zc1, zc2, pi, cum, V = cache
    x = X[s]
    _layer(W1, b1, x, za1[s], True)
    _layer(W2, b2, za1[s], za2[s], True)
    _layer(W3, b3, za2[s], logit, False)
    n_a = logit.shape[0]
    m = logit[0]
    for b in range(1, n_a):
        if logit[b] > m:
            m = logit[b]
    total = 0.0
    for b in range(n_a):
        d = logit[b] - m
        e = math.exp(d) if d != 0.0 else 1.0
        pi[s, b] = e
        total += e
    inv = 1.0 / total
    c = 0.0
    for b in range(n_a):
        p = pi[s, b] * inv
        pi[s, b] = p
        c += p
        cum[s, b] = c
    _layer(C1, c1, x, zc1[s], True)
    _layer(C2, c2, zc1[s], zc2[s], True)
    _layer(C3, c3, zc2[s], logit[:1], False)
    V[s] = logit[0]


@njit(cache=True, nogil=True)
def _backward_state(x, z1, z2, go, net, grads, d1, d2):
    """grads += Σ_b go[b] ∂out_b(x)/∂p: backprop of the output gradients `go` at input x (hidden outputs
    z1, z2) through `net` (W1, b1, W2, b2, W3, b3; W as (inputs, units)) into `grads`, in the order of
    `network_learner.backprop` (each back-propagated sum over a layer's units ascending). A unit that is off
    (relu' = 0) passes back an exact 0, which adds nothing to any sum."""
    W1, b1, W2, b2, W3, b3 = net
    G1, g1, G2, g2, G3, g3 = grads
    h2, n_out = W3.shape
    h1 = W2.shape[0]
    for k in range(h2):
        d2[k] = 0.0
    for b in range(n_out):
        gb = go[b]
        g3[b] += gb
        for k in range(h2):
            d2[k] += gb * W3[k, b]
    for k in range(h2):
        for b in range(n_out):
            G3[k, b] += z2[k] * go[b]
        if not z2[k] > 0.0:
            d2[k] = 0.0
    for i in range(h2):
        g2[i] += d2[i]
    for k in range(h1):
        zk = z1[k]
        for i in range(h2):
            G2[k, i] += zk * d2[i]
        d1[k] = 0.0
    for i in range(h2):  # d1[k] = Σ_i W2[k, i] d2[i], i ascending, for all k at once (independent lanes)
        di = d2[i]
        if di != 0.0:  # an off unit adds exactly nothing
            for k in range(h1):
                d1[k] += W2[k, i] * di
    for k in range(h1):
        if not z1[k] > 0.0:
            d1[k] = 0.0
    for i in range(h1):
        g1[i] += d1[i]
    for k in range(x.shape[0]):
        xk = x[k]
        for i in range(h1):
            G1[k, i] += xk * d1[i]


@njit(cache=True, nogil=True, error_model="numpy")  # no zero-division check in the loop: it vectorises
def _candidates(x, acc, g, cand, lr, eps, adagrad):
    """cand = x + lr g (SGD) or x + lr g / (sqrt(acc + g²) + ε) (AdaGrad), elementwise (vectorised); returns
    how many candidates are not finite or above EXPLODE (an integer count, which vectorises too)."""
    for j in range(x.shape[0]):
        gj = g[j]
        if adagrad:
            cand[j] = x[j] + lr * gj / (math.sqrt(acc[j] + gj * gj) + eps)
        else:
            cand[j] = x[j] + lr * gj
    bad = 0
    for j in range(x.shape[0]):
        bad += not abs(cand[j]) <= EXPLODE  # NaN fails the comparison
    return bad


@njit(cache=True, nogil=True)
def _finite_and_big(cand, scale):
    """(all finite, max |scale · cand|), exactly (the rare path: some candidate is bad, or ω is projected)."""
    finite, big = True, 0.0
    for j in range(cand.shape[0]):
        v = cand[j] * scale if scale != 1.0 else cand[j]
        finite &= math.isfinite(v)
        big = max(big, abs(v))
    return finite, big


@njit(cache=True, nogil=True, fastmath={"reassoc", "nsz"})
def _sq_estimate(x):
    """‖x‖², summed in any order (vectorised): only to tell that ‖x‖ is clearly inside the ball (then the
    exact left-to-right sum, whose rounding differs by ~1e-15 relative, would say the same)."""
    sq = 0.0
    for j in range(x.shape[0]):
        sq += x[j] * x[j]
    return sq


@njit(cache=True, nogil=True)
def _commit(x, acc, g, cand, scale, adagrad):
    """x = scale · cand, AdaGrad's sums += g², and g back to 0 for the next iteration."""
    for j in range(x.shape[0]):
        gj = g[j]
        x[j] = cand[j] * scale if scale != 1.0 else cand[j]
        if adagrad:
            acc[j] += gj * gj
        g[j] = 0.0


@njit(cache=True, nogil=True)
def _sq(x):
    sq = 0.0
    for j in range(x.shape[0]):
        sq += x[j] * x[j]
    return sq


@njit(cache=True, nogil=True)
def _kernel(tables, settings, scratch, flat, actor, critic, ga_v, gc_v, scalars, max_samples, max_iters, stops, snaps):
    """Iterations of Algorithm 1 with the networks until the budget or a divergence (state in place);
    snapshots at `stops` as `kernels._kernel`. Returns the new scalars."""
    out_next, out_reward, out_done, cum_out, n_out, det, init_states, init_cum, X = tables
    is_mac, jm, vanilla_n, theory, adagrad, draw_start, restart, ep_len = settings[:8]
    lr_actor, lr_critic, lr_reward, radius, nu, sigma, eps, level_cdf = settings[8:]
    stamp, za1, za2, zc1, zc2, pi, cum, V, ps, pa, pr, ca, cv, touched, mark, d1, d2 = scratch[:17]
    go_c, ga, gc, cand_a, cand_c, logit = scratch[17:]
    theta, omega, actor_acc, critic_acc, visits, rollout_counts, last_path, rng = flat
    eta, h_sq_sum, reward_sum, cur, t, samples, ep, path_len = scalars
    n_a = pi.shape[1]
    cache = (za1, za2, zc1, zc2, pi, cum, V)
    for s in range(stamp.shape[0]):  # θ, ω may have changed between calls
        stamp[s] = -1
    nxt, n_stops = 0, stops.shape[0]
    status = 0
    done = 0
    stream = (rng[0], rng[1], rng[2], rng[3])
    while samples < max_samples and done < max_iters:
        done += 1
        u = stream
        # line 4 (first half): the first state
        s = cur
        ep_new = ep
        if draw_start:
            ui, u = _uniform(u)
            if restart or ep >= ep_len:
                q = 0
                for z in range(init_states.shape[0] - 1):
                    q += ui >= init_cum[z]
                s = init_states[q]
                ep_new = 0
        # line 3: the rollout length
        N = vanilla_n
        if is_mac:
            ul, u = _uniform(u)
            J = 1
            for j in range(level_cdf.shape[0]):
                J += ul >= level_cdf[j]
            N = (1 << J) if J <= jm else 1
        # lines 4-7: the rollout, each state's forward pass once per iteration
        n = N
        for i in range(N):
            if stamp[s] != t:
                _forward_state(s, X, actor, critic, cache, logit)
                stamp[s] = t
            ua, u = _uniform(u)
            uo, u = _uniform(u)
            a = 0
            for b in range(n_a - 1):
                a += ua >= cum[s, b]
            o = 0
            if not det[s, a]:
                for q in range(n_out[s, a] - 1):
                    o += uo >= cum_out[s, a, q]
            s2 = out_next[s, a, o]
            ps[i], pa[i], pr[i] = s, a, out_reward[s, a, o]
            s = s2
            if ep_len > 0:
                ep_new += 1
                end = out_done[ps[i], a, o]
                if end or ep_new >= ep_len:
                    n = i + 1
                    if end:
                        ep_new = 0
                    break
        ps[n] = s
        if stamp[s] != t:
            _forward_state(s, X, actor, critic, cache, logit)
            stamp[s] = t
        cut = n < N
        N = n
        # line 8: the samples' output gradients, summed per state, then one backprop per state
        f = 0.0
        n_t = 0
        half = N // 2
        for i in range(N):
            if not is_mac:
                w = 1.0 / N
            elif N == 1:
                w = 1.0
            elif cut:
                w = (1.0 if i == 0 else 0.0) + 1.0 - (N / half if i < half else 0.0)
            elif i == 0:
                w = 0.0
            else:
                w = -1.0 if i < half else 1.0
            if w == 0.0:
                continue
            si, ai, ri = ps[i], pa[i], pr[i]
            delta = ri - eta + V[ps[i + 1]] - V[si]
            cw = w * delta
            f += w * (ri - eta)
            for b in range(n_a):
                ca[si, b] += cw * ((1.0 if b == ai else 0.0) - pi[si, b])
            cv[si] += cw
            if not mark[si]:
                mark[si] = True
                touched[n_t] = si
                n_t += 1
        for q in range(n_t):
            si = touched[q]
            _backward_state(X[si], za1[si], za2[si], ca[si], actor, ga_v, d1, d2)
            go_c[0] = cv[si]
            _backward_state(X[si], zc1[si], zc2[si], go_c, critic, gc_v, d1, d2)
            for b in range(n_a):
                ca[si, b] = 0.0
            cv[si] = 0.0
            mark[si] = False

        # step sizes
        new_h_sq = h_sq_sum
        if theory:
            new_h_sq = h_sq_sum + _sq(ga)
            gamma = lr_reward * (1.0 + t) ** (-nu)
            beta = lr_critic * (1.0 + t) ** (-nu)
            alpha = lr_actor * (1.0 + t) ** (-sigma) / math.sqrt(new_h_sq) if new_h_sq > 0.0 else 0.0
        else:
            gamma, beta, alpha = lr_reward, lr_critic, lr_actor

        # line 9: candidates, the projection, checks, then the commit
        eta_new = eta + gamma * f
        bad_a = _candidates(theta, actor_acc, ga, cand_a, alpha, eps, adagrad)
        bad_c = _candidates(omega, critic_acc, gc, cand_c, beta, eps, adagrad)
        fin_a, big_a, fin_c, big_c = True, 0.0, True, 0.0
        if bad_a:
            fin_a, big_a = _finite_and_big(cand_a, 1.0)
        if bad_c:
            fin_c, big_c = _finite_and_big(cand_c, 1.0)
        scale = 1.0
        finite = fin_a and fin_c and math.isfinite(eta_new)
        if finite and not _sq_estimate(cand_c) < _NEAR * radius * radius:  # near or outside the ball: exactly
            norm = math.sqrt(_sq(cand_c))  # left to right, as `learners.squared_norm`
            if norm > radius:
                scale = radius / norm
                _, big_c = _finite_and_big(cand_c, scale)
        if not finite or max(big_a, big_c, abs(eta_new)) > EXPLODE:
            status = 1 if not finite else 2
            for j in range(ga.shape[0]):
                ga[j] = 0.0
            for j in range(gc.shape[0]):
                gc[j] = 0.0
            break
        _commit(theta, actor_acc, ga, cand_a, 1.0, adagrad)
        _commit(omega, critic_acc, gc, cand_c, scale, adagrad)
        eta = eta_new
        h_sq_sum = new_h_sq
        stream = u

        # bookkeeping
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
        if nxt < n_stops and samples >= stops[nxt]:
            snaps.theta[nxt] = theta
            snaps.omega[nxt] = omega
            snaps.eta[nxt], snaps.reward_sum[nxt] = eta, reward_sum
            snaps.samples[nxt], snaps.t[nxt] = samples, t
            nxt += 1
            while nxt < n_stops and stops[nxt] <= samples:
                nxt += 1

    rng[0], rng[1], rng[2], rng[3] = stream
    return eta, h_sq_sum, reward_sum, cur, t, samples, ep, path_len, status


def workspace(mdp: TabularMDP, cfg: LearnerConfig, X: np.ndarray) -> NetWork:
    """Tables, settings and scratch space for `run_fast`, made once per (MDP, config, inputs)."""
    from mac_core.model import network  # the layout of the flat parameters (plain numpy, no learner code)

    cum_out, n_out = outcome_tables(mdp)
    init_states, init_cum = initial_tables(mdp)
    X = np.ascontiguousarray(X, dtype=np.float64)
    tables = (mdp.out_next, mdp.out_reward, mdp.out_done, cum_out, n_out, n_out == 1, init_states, init_cum, X)
    jm = int(cfg.t_max).bit_length() - 1
    paper = cfg.mlmc_variant == "paper"
    level_cdf = np.array(
        [1.0 - 2.0**-j if paper else ((1.0 - 2.0**-j) / (1.0 - 2.0**-jm) if j < jm else 2.0) for j in range(1, jm + 1)]
    )
    lr_actor, lr_critic, lr_reward = (float(x) for x in cfg.step_sizes)
    settings = (
        cfg.method == "mac",
        jm,
        int(cfg.rollout),
        cfg.schedule == "theory",
        bool(cfg.adagrad),
        bool(draws_start(cfg)),
        cfg.rollout_start == "restart",
        int(cfg.episode_length),
        lr_actor,
        lr_critic,
        lr_reward,
        float(cfg.critic_radius),
        float(cfg.nu),
        float(cfg.sigma),
        float(cfg.adagrad_eps),
        level_cdf,
    )
    n_s, n_a, n_in = mdp.n_states, mdp.n_actions, X.shape[1]
    h1, h2 = network.HIDDEN
    n_max = max_rollout_length(cfg)
    n_pa, n_pc = network.n_params(n_in, n_a), network.n_params(n_in, 1)
    scratch = (
        np.full(n_s, -1, dtype=np.int64),  # stamp: the iteration a state's caches are of
        np.zeros((n_s, h1)),
        np.zeros((n_s, h2)),
        np.zeros((n_s, h1)),
        np.zeros((n_s, h2)),
        np.zeros((n_s, n_a)),  # π
        np.zeros((n_s, n_a)),  # cumulative π
        np.zeros(n_s),  # V
        np.zeros(n_max + 1, dtype=np.int64),  # the rollout's states, actions, rewards
        np.zeros(n_max, dtype=np.int64),
        np.zeros(n_max),
        np.zeros((n_s, n_a)),  # the actor's output gradients per state
        np.zeros(n_s),  # the critic's
        np.zeros(n_max, dtype=np.int64),  # touched states
        np.zeros(n_s, dtype=np.bool_),
        np.zeros(h1),
        np.zeros(h2),
        np.zeros(1),
        np.zeros(n_pa),  # the flat gradients h and g
        np.zeros(n_pc),
        np.zeros(n_pa),  # the candidates
        np.zeros(n_pc),
        np.zeros(n_a),  # one state's logits
    )
    return NetWork(tables, settings, scratch, (n_in, h1, h2, n_a))


def run_fast(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    X: np.ndarray,
    state: LearnerState,
    max_samples: int,
    max_iters: int,
    work: NetWork | None = None,
    stops: np.ndarray | None = None,
    snaps: Snapshots | None = None,
    checked: bool = False,
) -> int:
    """`network_learner.run`, compiled: uniforms from `state.rng`, the state updated in place; returns the
    iterations done. `work` is `workspace(mdp, cfg, X)`, reused; `stops`/`snaps` as `kernels.run_fast`."""
    from mac_core.model import network

    if not checked:
        check_shapes(mdp, cfg, X, state)
    if state.status != 0 or state.samples >= max_samples or max_iters <= 0:
        return 0
    work = workspace(mdp, cfg, X) if work is None else work
    n_in, _, _, n_a = work.sizes
    ga, gc = work.scratch[18], work.scratch[19]
    flat = (
        state.theta,
        state.omega,
        state.actor_accum,
        state.critic_accum,
        state.visits,
        state.rollout_counts,
        state.last_path,
        state.rng,
    )
    views = (
        tuple(network.unpack(state.theta, n_in, n_a)),
        tuple(network.unpack(state.omega, n_in, 1)),
        tuple(network.unpack(ga, n_in, n_a)),
        tuple(network.unpack(gc, n_in, 1)),
    )
    scalars = (
        float(state.eta),
        float(state.h_sq_sum),
        float(state.reward_sum),
        int(state.state),
        int(state.t),
        int(state.samples),
        int(state.episode_samples),
        int(state.last_path_len),
    )
    t0 = state.t
    if stops is None:
        stops, snaps = np.empty(0, dtype=np.int64), snapshots(0, state)
    else:
        snaps.samples[: stops.size] = -1
    out = _kernel(
        work.tables, work.settings, work.scratch, flat, *views, scalars, int(max_samples), int(max_iters), stops, snaps
    )
    state.eta, state.h_sq_sum, state.reward_sum = float(out[0]), float(out[1]), float(out[2])
    state.state, state.t, state.samples = int(out[3]), int(out[4]), int(out[5])
    state.episode_samples, state.last_path_len, state.status = int(out[6]), int(out[7]), int(out[8])
    return state.t - t0
