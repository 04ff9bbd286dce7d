"""The learner of `learners.py`, compiled with numba: same maths, same random stream, same results.

`run_fast(mdp, cfg, phi, state, max_samples, max_iters)` has the contract of `learners.run`; a test runs
both from the same state and asserts identical θ, ω, η, counters and stream. This file imports no readable
code: only the settings (`config.py`), the state (`state.py`) and the model (`mdp.py`) it reads.

The loop of `_kernel` calls one small compiled helper per line of Algorithm 1: `_start` (line 4's first
state), `_level` (line 3), `_rollout` (lines 4-7, and line 8 as the samples come), `_terms` (line 8
after a rollout cut by its episode), `_update` (line 9, one code for the actor's rows and the critic's
coordinates), `_projection`; `_undo` takes back a rejected step. What makes it fast (docs/design.md §8):
- uniforms are drawn inline (`_uniform`: xoshiro256+, the generator of `xoshiro.py`; its state is a tuple
  in registers during the call and lives in `LearnerState.rng` between calls), so nothing is pre-drawn
  and a call may run any number of iterations;
- each state's softmax row and its cumulative sums are cached; after an update only touched rows are
  recomputed (one reciprocal per row; no exp for the largest logit, whose exp(0) is 1); the action is
  chosen branch-free, a = Σ_b [u >= c_b]; outcomes are looked up directly where a cell is deterministic
  (one outcome), inverted from the cumulative outcome row otherwise;
- the level is one comparison per level with precomputed thresholds (no powers in the loop);
- the MLMC combination is a per-sample weight (0 for the first sample, -1 for the rest of the first half,
  +1 for the second half; 1/N for vanilla); without episodes the weights are known before the rollout, so
  each sample's terms are added while the next step's lookups are under way; a sample of weight 0 adds
  exactly nothing and is skipped (its row is not touched);
- line 9 is done in place in one pass over the touched rows (the old values kept, to undo the rare
  rejected step), instead of candidates, checks and a commit;
- one-hot ("tabular") features take a sparse path: V(s) = ω[s], g and h touch only visited rows;
- Σ‖h‖² is summed (over rows kept ascending, the reference's order) only under the "theory" schedule;
- ‖ω‖² for the projection is kept incrementally and recomputed exactly near the boundary (so the decision
  and the scale factor are the reference's) and every `_RENORM_EVERY` iterations;
- indices read from arrays (states, a rollout's length) are marked non-negative (`_index`), so indexing
  with them skips numba's negative-index wraparound (~7%);
- the number of actions is compiled in (`_kernel`'s last argument is a tuple of that length), so the
  per-action loops unroll;
- scratch arrays and tables are made once per run (`workspace`) and reused by every call;
- one call runs past any number of record points, copying the state at each (`stops`, `snapshots`), so a
  Trainer calls it once per chunk, not once per record (each call refreshes the cache and unpacks ~30
  arrays, and in a busy server each return to Python waits for the GIL).
The kernel releases the GIL (`nogil=True`), so runs in threads use both cores.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from mac_core.model.mdp import TabularMDP, initial_tables, outcome_tables
from mac_core.truth.libm import bind_c_math

from .config import LearnerConfig
from .learner_state import EXPLODE, LearnerState, check_shapes, draws_start, max_rollout_length

bind_c_math()  # before any compiled code is loaded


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


@intrinsic
def _index(typingctx, i):
    """i, which the caller knows is >= 0 (a state read from a table, a rollout's length): told to LLVM
    (`llvm.assume`), so that indexing with it skips numba's negative-index wraparound (an action, a sum of
    comparisons, needs no telling: LLVM sees it is >= 0)."""

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.assume", fnty=ir.FunctionType(ir.VoidType(), [ir.IntType(1)]))
        builder.call(fn, [builder.icmp_signed(">=", args[0], ir.Constant(args[0].type, 0))])
        return args[0]

    return i(i), codegen


_RENORM_EVERY = 1024
_NEAR = 1.0 - 1e-9  # ‖ω‖² above NEAR·R² is recomputed exactly before the projection decision
_TO_UNIT = 2.0**-53


class Model(NamedTuple):
    """The MDP's tables the kernel reads (`mdp.py`'s outcome and initial tables; Φ for non-tabular features)."""

    out_next: np.ndarray
    out_reward: np.ndarray
    out_done: np.ndarray
    cum_out: np.ndarray
    n_out: np.ndarray
    deterministic: np.ndarray
    """(S, A): the cell has one outcome (looked up directly, no uniform inverted)."""
    init_states: np.ndarray
    init_cum: np.ndarray
    phi: np.ndarray
    """Φ, or a 1×1 placeholder for one-hot features (V(s) = ω[s])."""


class Settings(NamedTuple):
    """A learner's settings as the kernel reads them (resolved from its `LearnerConfig`)."""

    is_mac: bool
    jm: int
    """The largest level: T_max = 2^jm."""
    vanilla_n: int
    theory: bool
    adagrad: bool
    tabular: bool
    draw_start: bool
    restart: bool
    ep_len: int
    lr_actor: float
    lr_critic: float
    lr_reward: float
    radius: float
    nu: float
    sigma: float
    eps: float
    level_cdf: np.ndarray
    """P(J ≤ j) for j = 1..jm, as `estimators.level_cdf` (2.0: the last level of "reference-code" is certain)."""


class Scratch(NamedTuple):
    """Scratch space made once per run and reused by every call."""

    pi: np.ndarray
    """(S, A) softmax rows, cached."""
    cum: np.ndarray
    """(S, A) their cumulative sums, cached."""
    path_states: np.ndarray
    """s_1..s_{N+1} of the rollout."""
    path_actions: np.ndarray
    path_rewards: np.ndarray
    touched: np.ndarray
    """The distinct rows s_i of the rollout, ascending."""
    mark: np.ndarray
    """Which rows are in `touched`."""
    h: np.ndarray
    """(S, A) the actor's estimate: only touched rows are ever non-zero."""
    g: np.ndarray
    """(k,) the critic's estimate."""
    saved_actor: np.ndarray
    """θ and its AdaGrad sums on the touched rows, before the update (to undo a rejected step)."""
    saved_critic: np.ndarray
    """ω and its AdaGrad sums on the changing coordinates, before the update."""
    critic_coords: np.ndarray
    """Every critic coordinate 0..k-1 (dense features change them all)."""


class Work(NamedTuple):
    """Everything `run_fast` needs besides the state (`workspace`)."""

    model: Model
    settings: Settings
    scratch: Scratch


class StateArrays(NamedTuple):
    """The arrays of a `LearnerState` the kernel updates in place."""

    theta: np.ndarray
    omega: np.ndarray
    actor_accum: np.ndarray
    critic_accum: np.ndarray
    visits: np.ndarray
    rollout_counts: np.ndarray
    last_path: np.ndarray
    rng: np.ndarray


class Scalars(NamedTuple):
    """The scalars of a `LearnerState`, passed in and returned by `_kernel`."""

    eta: float
    h_sq_sum: float
    reward_sum: float
    cur: int
    """The current state s."""
    t: int
    samples: int
    episode_samples: int
    path_len: int
    status: int


class Snapshots(NamedTuple):
    """Room for copies of a run's state at record points, one slot per point (`snapshots`)."""

    theta: np.ndarray
    omega: np.ndarray
    eta: np.ndarray
    reward_sum: np.ndarray
    samples: np.ndarray
    """-1: the slot's point was passed at once with the one before, or not reached."""
    t: np.ndarray


@njit(cache=True, nogil=True, inline="always")
def _uniform(rng):
    """(the next uniform in [0, 1), the stream's next state) of the stream `rng` (a tuple of 4 uint64 words,
    kept in registers: an array would be reloaded after every store): xoshiro256+."""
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


@njit(cache=True, nogil=True, inline="always")
def _refresh_row(theta, pi, cum, s, n_a):
    """pi[s], cum[s] from theta[s] (n_a actions): the floating-point order of `learners.policy_row`."""
    m = theta[s, 0]
    for b in range(1, n_a):
        if theta[s, b] > m:
            m = theta[s, b]
    total = 0.0
    for b in range(n_a):
        d = theta[s, b] - m
        e = math.exp(d) if d != 0.0 else 1.0  # exp(0) = 1 exactly: the largest logit needs no exp
        pi[s, b] = e
        total += e
    inv = 1.0 / total
    c = 0.0
    for b in range(n_a):
        p = pi[s, b] * inv
        pi[s, b] = p
        c += p
        cum[s, b] = c


@njit(cache=True, nogil=True, inline="always")
def _start(rng, init_states, init_cum, cur, ep, draw_start, restart, ep_len):
    """Line 4 (first half): (s^1_t, episode samples so far, stream); a draw from the initial law on "restart"
    or after an episode's time-out (the uniform is taken whenever the config may restart)."""
    if not draw_start:
        return cur, ep, rng
    ui, rng = _uniform(rng)
    if restart or ep >= ep_len:
        q = 0
        for z in range(init_states.shape[0] - 1):
            q += ui >= init_cum[z]
        return _index(init_states[q]), 0, rng
    return cur, ep, rng


@njit(cache=True, nogil=True, inline="always")
def _level(rng, level_cdf, jm):
    """Line 3: (the rollout length N = 2^J (or 1 above T_max), stream), J = 1 + #{j : u >= P(J <= j)}."""
    u, rng = _uniform(rng)
    J = 1
    for j in range(level_cdf.shape[0]):
        J += u >= level_cdf[j]
    return ((1 << J) if J <= jm else 1), rng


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
def _add_sample(w, si, ai, ri, s2, frozen, terms, n_t):
    """Line 8 for one sample with weight w: g += w δ φ(s_i), h[s_i] += w δ (e_{a_i} - π(·|s_i)), s_i joins
    the touched rows (kept ascending if `ordered`: the order of `learners.squared_norm`, which the "theory"
    schedule's Σ‖h‖² needs). Returns (w (r_i - η), n_t).
    A sample with w = 0 is never passed here: it would add exactly nothing (δ is finite)."""
    eta, omega, phi, pi, tabular, ordered, n_a = frozen
    g, h, touched, mark = terms
    delta = ri - eta + _value(phi, omega, s2, tabular) - _value(phi, omega, si, tabular)
    cw = w * delta
    if tabular:
        g[si] += cw
    else:
        for j in range(g.shape[0]):
            g[j] += cw * phi[si, j]
    for b in range(n_a):
        h[si, b] += cw * ((1.0 if b == ai else 0.0) - pi[si, b])
    if not mark[si]:
        mark[si] = True
        q = n_t  # insertion into the ascending list of touched rows
        while ordered and q > 0 and touched[q - 1] > si:
            touched[q] = touched[q - 1]
            q -= 1
        touched[q] = si
        n_t += 1
    return w * (ri - eta), n_t


@njit(cache=True, nogil=True, inline="always")
def _rollout(rng, tables, cum, s, N, ep, ep_len, path, fused, is_mac, frozen, terms):
    """Lines 4-7: up to N steps from s into path = (ps, pa, pr); returns (n, episode samples, f, touched rows,
    stream).
    With episodes the rollout is cut where its episode ends (the goal, a trap, or the time-out). `fused`
    (no episodes, so the weights are known before the rollout): line 8's terms are added as the samples
    come, while the next step's lookups are under way; otherwise `_terms` adds them afterwards."""
    out_next, out_reward, out_done, cum_out, n_out, det = tables
    ps, pa, pr = path
    n_a = frozen[-1]
    f, n_t = 0.0, 0
    s = _index(s)
    for i in range(N):
        ua, rng = _uniform(rng)
        uo, rng = _uniform(rng)
        a = 0
        for b in range(n_a - 1):
            a += ua >= cum[s, b]
        o = 0
        if not det[s, a]:
            for q in range(n_out[s, a] - 1):
                o += uo >= cum_out[s, a, q]
        r = out_reward[s, a, o]
        s2 = _index(out_next[s, a, o])
        ps[i], pa[i], pr[i] = s, a, r
        if fused:
            w = _weight(i, N, is_mac, False)
            if w != 0.0:
                df, n_t = _add_sample(w, s, a, r, s2, frozen, terms, n_t)
                f += df
        if ep_len > 0:
            ep += 1
            end = out_done[s, a, o]
            if end or ep >= ep_len:
                ps[i + 1] = s2
                return i + 1, 0 if end else ep, f, n_t, rng
        s = s2
    ps[N] = s
    return N, ep, f, n_t, rng


@njit(cache=True, nogil=True, inline="always")
def _terms(N, cut, is_mac, frozen, path, terms):
    """Line 8 after the rollout (with episodes, whose cut changes the weights): (f, touched rows)."""
    ps, pa, pr = path
    f, n_t = 0.0, 0
    for i in range(N):
        w = _weight(i, N, is_mac, cut)
        if w != 0.0:
            df, n_t = _add_sample(w, _index(ps[i]), pa[i], pr[i], _index(ps[i + 1]), frozen, terms, n_t)
            f += df
    return f, n_t


@njit(cache=True, nogil=True, inline="always")
def _step(x, acc, grad, lr, eps, adagrad):
    """One coordinate's ascent step: x + lr·grad (SGD) or x + lr·grad / (sqrt(acc + grad²) + ε) (AdaGrad)."""
    if adagrad:
        return x + lr * grad / (math.sqrt(acc + grad * grad) + eps)
    return x + lr * grad


@njit(cache=True, nogil=True, inline="always")
def _update(x, acc, grad, i, q, lr, eps, adagrad, saved, finite, big, dsq, width):
    """Line 9 on row i of x (a row of θ, or one coordinate of ω seen as a row of width 1), in place:
    x ← step(x, grad), the AdaGrad sums take grad², grad is reset; the old values go to saved[:, q] (to undo
    a rejected step). One code for the actor and the critic. Returns (finite, big, dsq) updated: all finite
    so far, max |x'|, Σ (x'² - x²). `width` is x's row length (a compile-time constant: the loop unrolls)."""
    for b in range(width):
        old, gr = x[i, b], grad[i, b]
        saved[0, q, b] = old
        if adagrad:
            a = acc[i, b]
            saved[1, q, b] = a
            v = _step(old, a, gr, lr, eps, True)
            acc[i, b] = a + gr * gr
        else:
            v = _step(old, 0.0, gr, lr, eps, False)
        x[i, b] = v
        grad[i, b] = 0.0
        finite &= math.isfinite(v)
        big = max(big, abs(v))
        dsq += v * v - old * old
    return finite, big, dsq


@njit(cache=True, nogil=True, inline="always")
def _undo(x, acc, i, q, saved, adagrad):
    """Undo `_update` of row i (x and the AdaGrad sums take their saved values)."""
    for b in range(x.shape[1]):  # (rare: no need to unroll)
        x[i, b] = saved[0, q, b]
        if adagrad:
            acc[i, b] = saved[1, q, b]


@njit(cache=True, nogil=True, inline="always")
def _squared_norm(omega):
    """‖ω‖², left to right (as `learners.squared_norm`)."""
    sq = 0.0
    for j in range(omega.shape[0]):
        sq += omega[j] * omega[j]
    return sq


@njit(cache=True, nogil=True, inline="always")
def _projection(omega, sq, radius, exact):
    """Π onto ‖ω‖ <= R: (project?, scale, ‖ω‖² computed exactly?, ‖ω‖²). `sq` is kept incrementally; near R
    (or if `exact`) it is recomputed, so the decision and the factor are the reference's."""
    exact = exact or sq > _NEAR * radius * radius
    if not exact:
        return False, 1.0, False, sq
    sq = _squared_norm(omega)
    norm = math.sqrt(sq)
    project = norm > radius
    return project, (radius / norm if project else 1.0), True, sq


@njit(cache=True, nogil=True)
def _kernel(model, settings, work, state, scalars, max_samples, max_iters, stops, snaps, actions):
    """Iterations of Algorithm 1 until the budget or a divergence; the state is updated in place. `actions`
    is a tuple of n_a zeros: its length is part of its type, so n_a is compiled in (one specialisation per
    value, 5 for every grid) and the per-action loops unroll (~10% faster).

    `stops` (ascending sample counts) asks for snapshots: at the end of the first iteration whose samples
    reach stops[j], the state (θ, ω, η, reward sum, samples, t) is copied into slot j of `snaps`; the
    stops it passed at once are marked skipped (samples -1, as the caller leaves every slot it is given).
    So one call can run past many record points and the records are made after it, from the copies.
    Returns the state's new `Scalars`."""
    n_a = len(actions)
    init_states, init_cum, phi = _borrow(model.init_states), _borrow(model.init_cum), _borrow(model.phi)
    tables = (
        _borrow(model.out_next),
        _borrow(model.out_reward),
        _borrow(model.out_done),
        _borrow(model.cum_out),
        _borrow(model.n_out),
        _borrow(model.deterministic),
    )
    theta, omega = _borrow(state.theta), _borrow(state.omega)
    actor_acc, critic_acc = _borrow(state.actor_accum), _borrow(state.critic_accum)
    visits, rollout_counts = _borrow(state.visits), _borrow(state.rollout_counts)
    last_path, rng = _borrow(state.last_path), _borrow(state.rng)
    pi, cum = _borrow(work.pi), _borrow(work.cum)
    ps, pa, pr = _borrow(work.path_states), _borrow(work.path_actions), _borrow(work.path_rewards)
    touched, mark, h, g = _borrow(work.touched), _borrow(work.mark), _borrow(work.h), _borrow(work.g)
    saved_actor, saved_critic = _borrow(work.saved_actor), _borrow(work.saved_critic)
    all_k, level_cdf = _borrow(work.critic_coords), _borrow(settings.level_cdf)
    path, terms = (ps, pa, pr), (g, h, touched, mark)
    # the critic as k rows of one coordinate, so that `_update` serves both
    omega2, critic_acc2, g2 = omega.reshape(-1, 1), critic_acc.reshape(-1, 1), g.reshape(-1, 1)
    is_mac, jm, vanilla_n = settings.is_mac, settings.jm, settings.vanilla_n
    theory, adagrad, tabular = settings.theory, settings.adagrad, settings.tabular
    draw_start, restart, ep_len = settings.draw_start, settings.restart, settings.ep_len
    lr_actor, lr_critic, lr_reward = settings.lr_actor, settings.lr_critic, settings.lr_reward
    radius, nu, sigma, eps = settings.radius, settings.nu, settings.sigma, settings.eps
    eta, h_sq_sum, reward_sum = scalars.eta, scalars.h_sq_sum, scalars.reward_sum
    cur, t, samples, ep = scalars.cur, scalars.t, scalars.samples, scalars.episode_samples
    path_len = scalars.path_len
    fused = ep_len == 0
    snap_theta, snap_omega = _borrow(snaps.theta), _borrow(snaps.omega)
    snap_eta, snap_reward_sum = _borrow(snaps.eta), _borrow(snaps.reward_sum)
    snap_samples, snap_t = _borrow(snaps.samples), _borrow(snaps.t)
    nxt, n_stops = 0, stops.shape[0]

    for s in range(theta.shape[0]):  # θ may have been changed between calls: refresh the cache
        _refresh_row(theta, pi, cum, s, n_a)
    sq = _squared_norm(omega)
    since_renorm = 0
    status = 0
    done = 0
    stream = (rng[0], rng[1], rng[2], rng[3])  # the random stream, in registers
    while samples < max_samples and done < max_iters:
        done += 1
        # lines 3-8: the rollout and its terms f, g, h (`u` is the stream as it goes)
        s, ep_new, u = _start(stream, init_states, init_cum, cur, ep, draw_start, restart, ep_len)
        N = vanilla_n
        if is_mac:
            N, u = _level(u, level_cdf, jm)
        N = _index(N)
        frozen = (eta, omega, phi, pi, tabular, theory, n_a)  # what line 8 reads (rows ascending for "theory")
        n, ep_new, f, n_t, u = _rollout(u, tables, cum, s, N, ep_new, ep_len, path, fused, is_mac, frozen, terms)
        if not fused:
            f, n_t = _terms(n, n < N, is_mac, frozen, path, terms)
        N = _index(n)
        rows = touched[:n_t]
        crit = rows if tabular else all_k  # the critic coordinates that change
        every = crit.shape[0] == omega.shape[0]  # all of them (then ‖ω'‖² is always computed exactly)

        # step sizes (the "theory" actor step is normalised by Σ_k<=t ‖h_k‖², kept only there)
        new_h_sq = h_sq_sum
        if theory:
            hs = 0.0
            for si in rows:
                for b in range(theta.shape[1]):
                    hs += h[si, b] * h[si, b]
            new_h_sq = h_sq_sum + hs
            gamma = lr_reward * (1.0 + t) ** (-nu)
            beta = lr_critic * (1.0 + t) ** (-nu)
            alpha = lr_actor * (1.0 + t) ** (-sigma) / math.sqrt(new_h_sq) if new_h_sq > 0.0 else 0.0
        else:
            gamma, beta, alpha = lr_reward, lr_critic, lr_actor

        # line 9 in place: η, θ (the touched rows), ω (its changing coordinates), then the projection;
        # a rejected iteration (non-finite, or above EXPLODE) is undone and stops the run
        eta_new = eta + gamma * f
        fin_a, big_a, fin_c, big_c, dsq = True, 0.0, True, 0.0, 0.0
        for q in range(n_t):  # θ's touched rows (and with one-hot features, their ω coordinates)
            si = _index(touched[q])
            fin_a, big_a, _ = _update(
                theta, actor_acc, h, si, q, alpha, eps, adagrad, saved_actor, fin_a, big_a, 0.0, n_a
            )
            _refresh_row(theta, pi, cum, si, n_a)
            mark[si] = False
            if tabular:
                fin_c, big_c, dsq = _update(
                    omega2, critic_acc2, g2, si, q, beta, eps, adagrad, saved_critic, fin_c, big_c, dsq, 1
                )
        if not tabular:  # every coordinate of ω changes
            for j in range(omega.shape[0]):
                fin_c, big_c, dsq = _update(
                    omega2, critic_acc2, g2, j, j, beta, eps, adagrad, saved_critic, fin_c, big_c, dsq, 1
                )
        finite = fin_a and fin_c and math.isfinite(eta_new)
        project, scale, exact, sq_new = False, 1.0, False, sq + dsq
        big = False
        if finite:
            project, scale, exact, sq_new = _projection(omega, sq_new, radius, every or since_renorm >= _RENORM_EVERY)
        if project:  # every coordinate is scaled: check the scaled values
            for j in range(omega.shape[0]):
                v = omega[j] * scale
                big = big or not math.isfinite(v) or abs(v) > EXPLODE
        else:
            big = big_c > EXPLODE
        big = big or big_a > EXPLODE or abs(eta_new) > EXPLODE
        if not finite or big:
            status = 1 if not finite else 2
            for q in range(n_t):
                _undo(theta, actor_acc, touched[q], q, saved_actor, adagrad)
                _refresh_row(theta, pi, cum, touched[q], n_a)
            for q in range(crit.shape[0]):
                _undo(omega2, critic_acc2, crit[q], q, saved_critic, adagrad)
            break
        if project:
            for j in range(omega.shape[0]):
                omega[j] = omega[j] * scale
        eta = eta_new
        if project or (exact and not every):
            sq = _squared_norm(omega)
            since_renorm = 0
        else:
            sq = sq_new
            since_renorm += 1
        h_sq_sum = new_h_sq
        stream = u

        # bookkeeping: the next rollout starts where this one ended
        cur = ps[N]
        ep = ep_new
        t += 1
        samples += N
        for i in range(N):
            visits[_index(ps[i])] += 1
            reward_sum += pr[i]
        rollout_counts[N] += 1
        for i in range(N + 1):
            last_path[i] = ps[i]
        path_len = N + 1
        if nxt < n_stops and samples >= stops[nxt]:  # a record point: a copy of the state for it
            snap_theta[nxt] = theta
            snap_omega[nxt] = omega
            snap_eta[nxt], snap_reward_sum[nxt] = eta, reward_sum
            snap_samples[nxt], snap_t[nxt] = samples, t
            nxt += 1
            while nxt < n_stops and stops[nxt] <= samples:
                nxt += 1

    rng[0], rng[1], rng[2], rng[3] = stream  # a rejected iteration leaves it where the iteration began
    return Scalars(eta, h_sq_sum, reward_sum, cur, t, samples, ep, path_len, status)


def workspace(mdp: TabularMDP, cfg: LearnerConfig, phi: np.ndarray) -> Work:
    """Everything `run_fast` needs besides the state, made once per (MDP, config, features): the model
    tables, the settings, and scratch space."""
    cum_out, n_out = outcome_tables(mdp)
    init_states, init_cum = initial_tables(mdp)
    k = phi.shape[1]
    # the kernel reads Φ only for other features (one-hot: V(s) = ω[s]; no S×S copy)
    phi = np.zeros((1, 1)) if cfg.features == "tabular" else np.ascontiguousarray(phi, dtype=np.float64)
    model = Model(mdp.out_next, mdp.out_reward, mdp.out_done, cum_out, n_out, n_out == 1, init_states, init_cum, phi)
    jm = int(cfg.t_max).bit_length() - 1
    paper = cfg.mlmc_variant == "paper"
    level_cdf = np.array(
        [1.0 - 2.0**-j if paper else ((1.0 - 2.0**-j) / (1.0 - 2.0**-jm) if j < jm else 2.0) for j in range(1, jm + 1)]
    )
    lr_actor, lr_critic, lr_reward = (float(x) for x in cfg.step_sizes)
    settings = Settings(
        is_mac=cfg.method == "mac",
        jm=jm,
        vanilla_n=int(cfg.rollout),
        theory=cfg.schedule == "theory",
        adagrad=bool(cfg.adagrad),
        tabular=cfg.features == "tabular",
        draw_start=bool(draws_start(cfg)),
        restart=cfg.rollout_start == "restart",
        ep_len=int(cfg.episode_length),
        lr_actor=lr_actor,
        lr_critic=lr_critic,
        lr_reward=lr_reward,
        radius=float(cfg.critic_radius),
        nu=float(cfg.nu),
        sigma=float(cfg.sigma),
        eps=float(cfg.adagrad_eps),
        level_cdf=level_cdf,
    )
    n_s, n_a = mdp.n_states, mdp.n_actions
    n_max = max_rollout_length(cfg)
    scratch = Scratch(
        pi=np.empty((n_s, n_a)),
        cum=np.empty((n_s, n_a)),
        path_states=np.empty(n_max + 1, dtype=np.int64),
        path_actions=np.empty(n_max, dtype=np.int64),
        path_rewards=np.empty(n_max),
        touched=np.zeros(n_max, dtype=np.int64),
        mark=np.zeros(n_s, dtype=np.bool_),
        h=np.zeros((n_s, n_a)),
        g=np.zeros(k),
        saved_actor=np.empty((2, n_max, n_a)),
        saved_critic=np.empty((2, max(n_max, k), 1)),
        critic_coords=np.arange(k, dtype=np.int64),
    )
    return Work(model, settings, scratch)


def run_fast(
    mdp: TabularMDP,
    cfg: LearnerConfig,
    phi: np.ndarray,
    state: LearnerState,
    max_samples: int,
    max_iters: int,
    work: tuple | None = None,
    stops: np.ndarray | None = None,
    snaps: tuple | None = None,
    checked: bool = False,
) -> int:
    """`learners.run`, compiled: same contract (uniforms from `state.rng`), same results. Mutates `state`;
    returns the number of iterations done. `work` (optional) is `workspace(mdp, cfg, phi)`, reused.

    `stops` and `snaps` (optional, `snapshots(...)`): copies of the state at the first iteration end at or
    past each stop, as `_kernel` says; slot j's samples stay -1 for a stop passed at once with an earlier
    one or not reached. `checked`: the caller has checked the shapes of this state before (a Trainer)."""
    if not checked:
        check_shapes(mdp, cfg, phi, state)
    if state.status != 0 or state.samples >= max_samples or max_iters <= 0:
        return 0
    work = workspace(mdp, cfg, phi) if work is None else work
    arrays = StateArrays(
        state.theta,
        state.omega,
        state.actor_accum,
        state.critic_accum,
        state.visits,
        state.rollout_counts,
        state.last_path,
        state.rng,
    )
    scalars = Scalars(
        float(state.eta),
        float(state.h_sq_sum),
        float(state.reward_sum),
        int(state.state),
        int(state.t),
        int(state.samples),
        int(state.episode_samples),
        int(state.last_path_len),
        0,
    )
    t0 = state.t
    if stops is None:
        stops, snaps = np.empty(0, dtype=np.int64), snapshots(0, state)
    else:
        snaps.samples[: stops.size] = -1
    out = _kernel(
        work.model,
        work.settings,
        work.scratch,
        arrays,
        scalars,
        int(max_samples),
        int(max_iters),
        stops,
        snaps,
        (0,) * mdp.n_actions,
    )
    state.eta, state.h_sq_sum, state.reward_sum = out.eta, out.h_sq_sum, out.reward_sum
    state.state, state.t, state.samples = int(out.cur), int(out.t), int(out.samples)
    state.episode_samples, state.last_path_len, state.status = (
        int(out.episode_samples),
        int(out.path_len),
        int(out.status),
    )
    return state.t - t0


def snapshots(n: int, state: LearnerState) -> Snapshots:
    """Room for `n` copies of a run's state, for `run_fast(..., stops, snaps)`: θ, ω, η, the reward sum,
    samples and t per slot."""
    return Snapshots(
        theta=np.empty((n, *state.theta.shape)),
        omega=np.empty((n, *state.omega.shape)),
        eta=np.empty(n),
        reward_sum=np.empty(n),
        samples=np.full(n, -1, dtype=np.int64),
        t=np.full(n, -1, dtype=np.int64),
    )
