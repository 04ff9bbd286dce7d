"""`TabularMDP`: the model as arrays, built once and read by sampling, exact maths and the fast kernel.

Besides `P[s, a, s']` and the expected reward `R[s, a]`, the MDP keeps its *outcome tables*
(`out_prob`, `out_next`, `out_reward`, `out_done`, each (S, A, K)): the joint law of (next state, reward,
episode end) after (s, a), as gymnasium's toy_text `P[s][a] = [(prob, next, reward, done), ...]`. Samplers
draw an outcome from these, so a slippery step onto the goal pays its reward only when it really lands
there. `out_done` marks the outcomes that end an episode (landing on the goal or a trap, a gymnasium
terminal transition): the continuing task already sends them back to the initial distribution, and
learners with episodes (`episode_length` > 0) cut their rollout there.
"""

from __future__ import annotations

import numpy as np

from .grid import ALIASES, MOVES, PRESETS, GridSpec

_TOL = 1e-9


class TabularMDP:
    """A finite MDP with a continuing task.

    Attributes: `P` (S, A, S'), `R` (S, A), `initial` (S,), outcome tables `out_prob`, `out_next`,
    `out_reward`, `out_done` (S, A, K), `reachable` (S,) bool (reachable from `initial`), and for drawing: `shape` (rows, cols) or None, `coords` (S, 2) int (row, col)
    or None, `kinds` (S,) cell characters or None, `name`, `grid` (the GridSpec it came from, or None).
    """

    def __init__(self, P, R, initial, *, outcomes=None, shape=None, coords=None, kinds=None, name="", grid=None):
        """`P` (S, A, S') and `R` (S, A) dense, or `P=None` with `outcomes` (then P is built only if read,
        and `R` may be None: the outcomes' expected reward). Big grids are built the second way: a
        60×60 grid's dense P would take 518 MB."""
        initial = np.array(initial, dtype=np.float64)
        if P is None:
            if outcomes is None:
                raise ValueError("give P or the outcome tables")
            outcomes = _check_outcome_laws(outcomes, len(initial))
            out_prob, _, out_reward, _ = outcomes
            expected = (out_prob * out_reward).sum(axis=2)
            R = expected if R is None else np.array(R, dtype=np.float64)
            if R.shape != expected.shape or np.abs(R - expected).max() > 1e-8:
                raise ValueError("the outcome tables disagree with R")
            n_s = out_prob.shape[0]
        else:
            P = np.array(P, dtype=np.float64)
            R = np.array(R, dtype=np.float64)
            if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] < 1 or P.shape[1] < 1:
                raise ValueError(f"P must have shape (S, A, S), got {P.shape}")
            n_s, n_a = P.shape[:2]
            if R.shape != (n_s, n_a):
                raise ValueError(f"R must have shape {(n_s, n_a)}, got {R.shape}")
            if not (np.all(np.isfinite(P)) and np.all(np.isfinite(R))):
                raise ValueError("P, R and initial must be finite")
            bad = np.argwhere((P < -_TOL).any(axis=2) | (np.abs(P.sum(axis=2) - 1) > 1e-8))
            if len(bad):
                s, a = bad[0].tolist()
                raise ValueError(
                    f"each row P[s, a, :] must be a probability vector; P[{s}, {a}, :] has sum {P[s, a].sum():.12g}"
                    f" and minimum {P[s, a].min():.3g}"
                )
            outcomes = _outcomes_from_P(P, R) if outcomes is None else _check_outcomes(P, R, outcomes)
        if initial.shape != (n_s,):
            raise ValueError(f"initial must have shape {(n_s,)}, got {initial.shape}")
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(initial))):
            raise ValueError("P, R and initial must be finite")
        if np.any(initial < -_TOL) or abs(initial.sum() - 1) > 1e-8:
            raise ValueError("initial must be a probability vector")
        self._P, self.R, self.initial = P, R, initial
        self.out_prob, self.out_next, self.out_reward, self.out_done = (np.ascontiguousarray(x) for x in outcomes)
        self.shape = shape
        self.coords = None if coords is None else np.asarray(coords, dtype=np.int64)
        self.kinds = None if kinds is None else np.asarray(kinds)
        self.name = name
        self.grid = grid
        self.reachable = _reachable(self.out_prob, self.out_next, initial)
        for x in (
            self._P,
            self.R,
            self.initial,
            self.out_prob,
            self.out_next,
            self.out_reward,
            self.out_done,
            self.reachable,
        ):
            if x is not None:
                x.setflags(write=False)

    @property
    def P(self) -> np.ndarray:
        """P[s, a, s'] as a dense (S, A, S) array, built from the outcome tables when first read (and kept).
        The exact maths and the trainer never read it: they use the outcome tables."""
        if self._P is None:
            P = np.zeros((self.n_states, self.n_actions, self.n_states))
            s_idx, a_idx = np.indices(self.out_next.shape)[:2]
            np.add.at(P, (s_idx, a_idx, self.out_next), self.out_prob)
            P.setflags(write=False)
            self._P = P
        return self._P

    def to_dict(self) -> dict:
        """The MDP as plain JSON-able lists (outcome tables, initial law, drawing info); `from_dict` reads it."""
        d = {
            "out_prob": self.out_prob.tolist(),
            "out_next": self.out_next.tolist(),
            "out_reward": self.out_reward.tolist(),
            "out_done": self.out_done.tolist(),
            "initial": self.initial.tolist(),
            "name": self.name,
        }
        if self.shape is not None:
            d["shape"] = [int(x) for x in self.shape]
        if self.coords is not None:
            d["coords"] = self.coords.tolist()
        if self.kinds is not None:
            d["kinds"] = [str(k) for k in self.kinds]
        if self.grid is not None:
            d["grid"] = self.grid.to_json()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TabularMDP:
        grid = GridSpec.from_json(d["grid"]) if "grid" in d else None
        outcomes = (
            np.array(d["out_prob"]),
            np.array(d["out_next"], dtype=np.int64),
            np.array(d["out_reward"]),
            np.array(d["out_done"], dtype=np.bool_),
        )
        return cls(
            None,
            None,
            d["initial"],
            outcomes=outcomes,
            shape=tuple(d["shape"]) if "shape" in d else None,
            coords=d.get("coords"),
            kinds=d.get("kinds"),
            name=d.get("name", ""),
            grid=grid,
        )

    @property
    def n_states(self) -> int:
        return self.out_prob.shape[0]

    @property
    def n_actions(self) -> int:
        return self.out_prob.shape[1]

    @property
    def start_state(self) -> int:
        """The most likely initial state (the grid's S)."""
        return int(np.argmax(self.initial))

    def __repr__(self):
        return f"TabularMDP(name={self.name!r}, S={self.n_states}, A={self.n_actions})"

    # -- builders ------------------------------------------------------------------------------
    @classmethod
    def from_grid(cls, spec: GridSpec | str) -> TabularMDP:
        """Build the continuing-task MDP of a grid (docs/design.md §2). States: non-wall cells, row-major.

        `spec` is a GridSpec, a preset name (`PRESETS`) or map text. Landing on `G` (or `H`) earns the
        goal (trap) reward and puts the agent on `S`, so the goal and trap cells are states that are never
        occupied (`reachable` is False there). Actions 0 stay, 1 up, 2 down, 3 left, 4 right.
        """
        if isinstance(spec, str):
            spec = PRESETS[spec] if spec in PRESETS else GridSpec.from_text(spec)
        n_r, n_c = spec.shape
        cells = [(r, c) for r in range(n_r) for c in range(n_c) if spec.rows[r][c] != "#"]
        index = {cell: i for i, cell in enumerate(cells)}
        n_s, n_a = len(cells), len(MOVES)
        start = index[spec.start]
        table: list[list[dict]] = [[{} for _ in range(n_a)] for _ in range(n_s)]

        def land(s, r, c):
            """(next state, reward, episode ends) of a move that targets cell (r, c) from state s."""
            if not (0 <= r < n_r and 0 <= c < n_c) or spec.rows[r][c] == "#":
                return s, 0.0, False
            ch = spec.rows[r][c]
            if ch == "G":
                return start, float(spec.goal_reward), True
            if ch == "H":
                return start, float(spec.trap_reward), True
            return index[(r, c)], 0.0, False

        for s, (r, c) in enumerate(cells):
            sticky = spec.rows[r][c] == "~"
            for a in range(n_a):
                # effective action: a with prob 1 - slip, else uniform over all five
                for b in range(n_a):
                    pb = (1.0 - spec.slip) * (a == b) + spec.slip / n_a
                    if pb == 0.0:
                        continue
                    dr, dc = MOVES[b]
                    moves = [(1.0, land(s, r + dr, c + dc))]
                    if sticky and b != 0:
                        moves = [(spec.stick, (s, 0.0, False)), (1.0 - spec.stick, moves[0][1])]
                    for p, key in moves:
                        if p > 0.0:
                            table[s][a][key] = table[s][a].get(key, 0.0) + pb * p
        kinds = np.array([spec.rows[r][c] for r, c in cells])
        initial = np.zeros(n_s)
        initial[start] = 1.0
        return cls._from_table(table, initial, shape=(n_r, n_c), coords=cells, kinds=kinds, name=spec.name, grid=spec)

    @classmethod
    def from_gymnasium(cls, env) -> TabularMDP:
        """Read a toy_text env's `unwrapped.P`; terminal transitions go to the initial distribution.

        Works for FrozenLake-v1, CliffWalking-v1, Taxi-v4 and any env with the same convention.
        """
        u = env.unwrapped
        if not hasattr(u, "P"):
            raise ValueError("the environment has no tabular model `unwrapped.P` (toy_text convention)")
        n_s, n_a = int(u.observation_space.n), int(u.action_space.n)
        initial = getattr(u, "initial_state_distrib", None)
        if initial is None:
            initial = np.full(n_s, 1.0 / n_s)
        initial = np.asarray(initial, dtype=np.float64)
        initial = initial / initial.sum()
        restart = [(s0, p0) for s0, p0 in enumerate(initial) if p0 > 0]
        table: list[list[dict]] = [[{} for _ in range(n_a)] for _ in range(n_s)]
        for s in range(n_s):
            for a in range(n_a):
                for prob, nxt, rew, done in u.P[s][a]:
                    targets = restart if done else [(int(nxt), 1.0)]
                    for s2, p2 in targets:
                        key = (int(s2), float(rew), bool(done))
                        table[s][a][key] = table[s][a].get(key, 0.0) + float(prob) * p2
        shape = coords = kinds = None
        desc = getattr(u, "desc", None)
        if desc is not None and np.asarray(desc).size == n_s:  # FrozenLake: one cell a state. (Taxi's desc
            desc = np.asarray(desc)  # is a 7×11 picture of its 500 states: not a layout, so not used.)
            shape = desc.shape
            coords = [divmod(s, shape[1]) for s in range(n_s)]
            chars = (ch.decode() if isinstance(ch, bytes) else str(ch) for ch in desc.ravel())
            kinds = np.array([ALIASES.get(ch, ch) for ch in chars])
        elif hasattr(u, "shape") and int(np.prod(u.shape)) == n_s:
            shape = tuple(u.shape)
            coords = [divmod(s, shape[1]) for s in range(n_s)]
        name = getattr(env.spec, "id", "") if getattr(env, "spec", None) else type(u).__name__
        return cls._from_table(table, initial, shape=shape, coords=coords, kinds=kinds, name=name)

    @classmethod
    def _from_table(cls, table, initial, **kw) -> TabularMDP:
        n_s, n_a = len(table), len(table[0])
        k = max(len(t) for row in table for t in row)
        out_prob = np.zeros((n_s, n_a, k))
        out_next = np.zeros((n_s, n_a, k), dtype=np.int64)
        out_reward = np.zeros((n_s, n_a, k))
        out_done = np.zeros((n_s, n_a, k), dtype=np.bool_)
        for s in range(n_s):
            for a in range(n_a):
                items = sorted(table[s][a].items())
                total = sum(p for _, p in items)
                for i, ((s2, rew, done), p) in enumerate(items):
                    p = p / total  # removes rounding drift so rows sum to one
                    out_prob[s, a, i], out_next[s, a, i], out_reward[s, a, i], out_done[s, a, i] = p, s2, rew, done
                # pad with copies of the first outcome at probability 0 (never sampled)
                out_next[s, a, len(items) :] = out_next[s, a, 0]
        return cls(None, None, initial, outcomes=(out_prob, out_next, out_reward, out_done), **kw)


def _reachable(out_prob, out_next, initial):
    """States reachable from the support of `initial` under some sequence of actions (breadth-first search
    over the outcome tables: no S×S matrix)."""
    seen = initial > 0
    frontier = np.flatnonzero(seen)
    while len(frontier):
        nxt = np.unique(out_next[frontier][out_prob[frontier] > 0])
        frontier = nxt[~seen[nxt]]
        seen[frontier] = True
    return seen


def _check_outcome_laws(outcomes, n_s):
    """Outcome tables (S, A, K) on their own: laws over next states in range (no P to compare with);
    `out_done`, optional, is all False when not given."""
    if len(outcomes) == 3:
        outcomes = (*outcomes, np.zeros(np.shape(outcomes[0]), dtype=np.bool_))
    out_prob, out_next, out_reward, out_done = (np.asarray(x) for x in outcomes)
    if (
        out_prob.ndim != 3
        or out_prob.shape[0] != n_s
        or not (out_prob.shape == out_next.shape == out_reward.shape == out_done.shape)
    ):
        raise ValueError(f"outcome tables must all have shape ({n_s}, A, K)")
    out_prob = out_prob.astype(np.float64)
    out_next = out_next.astype(np.int64)
    out_reward = out_reward.astype(np.float64)
    if not (np.all(np.isfinite(out_prob)) and np.all(np.isfinite(out_reward))):
        raise ValueError("outcome tables must be finite")
    if out_next.min() < 0 or out_next.max() >= n_s:
        raise ValueError("out_next has a state index out of range")
    if np.any(out_prob < 0) or np.any(np.abs(out_prob.sum(axis=2) - 1) > 1e-8):
        raise ValueError("each out_prob[s, a, :] must be a probability vector")
    return out_prob, out_next, out_reward, out_done.astype(np.bool_)


def _check_outcomes(P, R, outcomes):
    """Outcome tables must be (S, A, K) laws whose marginals are exactly P and R (`out_done`, optional, is
    all False when not given)."""
    if len(outcomes) == 3:
        outcomes = (*outcomes, np.zeros(np.shape(outcomes[0]), dtype=np.bool_))
    out_prob, out_next, out_reward, out_done = (np.asarray(x) for x in outcomes)
    n_s, n_a, _ = P.shape
    if (
        out_prob.ndim != 3
        or out_prob.shape[:2] != (n_s, n_a)
        or not (out_prob.shape == out_next.shape == out_reward.shape == out_done.shape)
    ):
        raise ValueError(f"outcome tables must all have shape ({n_s}, {n_a}, K)")
    out_prob = out_prob.astype(np.float64)
    out_next = out_next.astype(np.int64)
    out_reward = out_reward.astype(np.float64)
    if out_next.min() < 0 or out_next.max() >= n_s:
        raise ValueError("out_next has a state index out of range")
    if np.any(out_prob < 0) or np.any(np.abs(out_prob.sum(axis=2) - 1) > 1e-8):
        raise ValueError("each out_prob[s, a, :] must be a probability vector")
    P_out = np.zeros_like(P)
    s_idx, a_idx = np.indices(out_next.shape)[:2]
    np.add.at(P_out, (s_idx, a_idx, out_next), out_prob)
    if np.abs(P_out - P).max() > 1e-8 or np.abs((out_prob * out_reward).sum(axis=2) - R).max() > 1e-8:
        raise ValueError("the outcome tables disagree with P or R")
    return out_prob, out_next, out_reward, out_done.astype(np.bool_)


def _outcomes_from_P(P, R):
    """Outcome tables when only P and R are given: the reward of (s, a) is R[s, a] whatever s' is."""
    n_s, n_a, _ = P.shape
    k = max(1, int((P > 0).sum(axis=2).max()))
    out_prob = np.zeros((n_s, n_a, k))
    out_next = np.zeros((n_s, n_a, k), dtype=np.int64)
    out_reward = np.repeat(R[:, :, None], k, axis=2).copy()
    out_done = np.zeros((n_s, n_a, k), dtype=np.bool_)
    for s in range(n_s):
        for a in range(n_a):
            nz = np.flatnonzero(P[s, a] > 0)
            out_prob[s, a, : len(nz)] = P[s, a, nz] / P[s, a, nz].sum()
            out_next[s, a, : len(nz)] = nz
            out_next[s, a, len(nz) :] = nz[0]
    return out_prob, out_next, out_reward, out_done


# -- what the learners' draws invert -------------------------------------------------------------------
def outcome_tables(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """(cumulative out_prob (S, A, K), n_out (S, A)): what the outcome draw inverts.

    n_out is 1 + the index of the last outcome with positive probability, so padding (probability 0) is
    never drawn even when rounding leaves the cumulative sum a hair below 1."""
    positive = mdp.out_prob > 0
    k = mdp.out_prob.shape[2]
    n_out = k - np.argmax(positive[:, :, ::-1], axis=2)
    return np.cumsum(mdp.out_prob, axis=2), n_out.astype(np.int64)


def initial_tables(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """(the states with positive initial probability, their cumulative probabilities): what a start draw inverts."""
    support = np.flatnonzero(mdp.initial > 0).astype(np.int64)
    return support, np.cumsum(mdp.initial[support])
