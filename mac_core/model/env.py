"""A gymnasium environment over a grid or any `TabularMDP`, registered as ``mac_core/GridWorld-v0``.

    import gymnasium as gym
    import mac_core.model.env  # registers the id (idempotent; `import mac_core` does it too once wired up)

    env = gym.make("mac_core/GridWorld-v0", map="paper-6x6")           # a preset name
    env = gym.make("mac_core/GridWorld-v0", map="S..\\n.#.\\n..G", slip=0.1)  # map text + GridSpec params
    env = gym.make("mac_core/GridWorld-v0", mdp=TabularMDP.from_gymnasium(gym.make("Taxi-v4")))

The task is *continuing* (average reward, docs/design.md §2): reaching the goal pays `goal_reward` and puts the
agent back on the start, so `terminated` is always False. The id is registered **without** a time limit:
an episode never ends unless you ask for one, e.g. ``gym.make(..., max_episode_steps=1000)`` (gymnasium then
adds its `TimeLimit` wrapper, which sets `truncated`).

Steps sample one outcome (next state, reward) from the MDP's outcome tables `out_prob / out_next /
out_reward` with `self.np_random`, so a slippery step onto the goal pays only when it really lands there,
and the same seed gives the same trajectory. Observations are state indices (non-wall cells, row-major).
Render modes: "ansi" (the map as text, agent `@`) and "rgb_array" (a small image drawn with numpy only).
"""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .grid import PRESETS, GridSpec
from .mdp import TabularMDP

ENV_ID = "mac_core/GridWorld-v0"

CELL_PX = 16
"""Side of one cell in the rgb_array image, in pixels."""

COLOURS = {
    "S": (120, 170, 230),  # start: blue
    "G": (90, 190, 100),  # goal: green
    ".": (240, 240, 240),  # free: light grey
    "#": (60, 60, 60),  # wall: dark grey
    "H": (220, 90, 80),  # trap: red
    "~": (235, 200, 110),  # sticky: sand
}
AGENT_COLOUR = (250, 160, 20)
_OUTSIDE = (255, 255, 255)  # cells that are not states of an MDP without a map (layout padding)


def _as_mdp(map, mdp, params) -> TabularMDP:
    """The MDP from exactly one of `map` (preset name, map text or GridSpec) and `mdp`."""
    if mdp is not None:
        if map is not None or params:
            raise ValueError("give either mdp=... or map=... (with grid parameters), not both")
        if not isinstance(mdp, TabularMDP):
            raise TypeError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
        return mdp
    if map is None:
        map = "paper-6x6"
    if isinstance(map, str):
        spec = PRESETS[map] if map in PRESETS else GridSpec.from_text(map)
    elif isinstance(map, GridSpec):
        spec = map
    else:
        raise TypeError(f"map must be a preset name, map text or GridSpec, got {type(map).__name__}")
    if params:
        spec = replace(spec, **params)  # validated again by GridSpec
    return TabularMDP.from_grid(spec)


class GridWorldEnv(gym.Env):
    """Continuing-task gymnasium env over a `TabularMDP` (see the module docstring)."""

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, map=None, mdp: TabularMDP | None = None, render_mode: str | None = None, **grid_params):
        """`map`: preset name, map text or GridSpec (default "paper-6x6"); `grid_params` (slip, goal_reward,
        trap_reward, stick) override the map's. Or `mdp`: any TabularMDP (then no map or grid parameters)."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        self.mdp = _as_mdp(map, mdp, grid_params)
        self.render_mode = render_mode
        m = self.mdp
        self.observation_space = spaces.Discrete(m.n_states)
        self.action_space = spaces.Discrete(m.n_actions)
        # Sampling an outcome: first k with u < cum[k]. Padding entries (probability 0) sit at the end;
        # `last` caps k at the last real outcome in case rounding leaves cum[-1] a hair below u.
        self._cum = np.cumsum(m.out_prob, axis=2)
        k = m.out_prob.shape[2]
        self._last = k - 1 - np.argmax((m.out_prob > 0)[:, :, ::-1], axis=2)
        self._layout = self._make_layout()
        self.state = m.start_state
        self.last_action: int | None = None
        self.last_reward = 0.0

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        init = self.mdp.initial
        self.state = int(np.searchsorted(np.cumsum(init), self.np_random.random(), side="right"))
        self.state = min(self.state, int(np.flatnonzero(init > 0)[-1]))
        self.last_action, self.last_reward = None, 0.0
        return self.state, self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}; actions are 0..{self.mdp.n_actions - 1}")
        s, a = self.state, int(action)
        k = int(np.searchsorted(self._cum[s, a], self.np_random.random(), side="right"))
        k = min(k, int(self._last[s, a]))
        self.state = int(self.mdp.out_next[s, a, k])
        reward = float(self.mdp.out_reward[s, a, k])
        self.last_action, self.last_reward = a, reward
        return self.state, reward, False, False, self._info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; use render_mode="ansi" or "rgb_array"')
            return None
        if self.render_mode == "ansi":
            return self._render_ansi()
        return self._render_rgb()

    # -- helpers ---------------------------------------------------------------------------------
    def _info(self) -> dict:
        info = {}
        if self.mdp.coords is not None:
            r, c = self.mdp.coords[self.state]
            info["cell"] = (int(r), int(c))
        return info

    def _make_layout(self):
        """(n_rows, n_cols, cell char per (row, col), state -> (row, col)) for drawing."""
        m = self.mdp
        if m.grid is not None:
            rows = m.grid.rows
            return len(rows), len(rows[0]), [list(r) for r in rows], m.coords
        if m.shape is not None and m.coords is not None:
            n_r, n_c = int(m.shape[0]), int(m.shape[1])
            chars = [[" "] * n_c for _ in range(n_r)]
            for s, (r, c) in enumerate(m.coords):
                chars[r][c] = str(m.kinds[s]) if m.kinds is not None else "."
            return n_r, n_c, chars, m.coords
        # no geometry (e.g. Taxi): lay the states out row-major in a near-square block
        n_c = int(np.ceil(np.sqrt(m.n_states)))
        n_r = -(-m.n_states // n_c)
        coords = np.array([divmod(s, n_c) for s in range(m.n_states)])
        chars = [[" "] * n_c for _ in range(n_r)]
        for s, (r, c) in enumerate(coords):
            chars[r][c] = "S" if s == m.start_state else "."
        return n_r, n_c, chars, coords

    def _render_ansi(self) -> str:
        n_r, n_c, chars, coords = self._layout
        grid = [row.copy() for row in chars]
        r, c = coords[self.state]
        grid[r][c] = "@"
        lines = ["".join(row) for row in grid]
        act = "" if self.last_action is None else f"  last action {self.last_action}, reward {self.last_reward:g}"
        lines.append(f"state {self.state}{act}")
        return "\n".join(lines) + "\n"

    def _render_rgb(self) -> np.ndarray:
        n_r, n_c, chars, coords = self._layout
        px = CELL_PX
        colours = np.array(
            [[COLOURS.get(ch, _OUTSIDE) if ch != " " else _OUTSIDE for ch in row] for row in chars], dtype=np.uint8
        )
        img = np.repeat(np.repeat(colours, px, axis=0), px, axis=1)
        img[::px, :, :] = 200  # thin grid lines
        img[:, ::px, :] = 200
        r, c = coords[self.state]
        yy, xx = np.mgrid[0:px, 0:px]
        centre = (px - 1) / 2
        disc = (yy - centre) ** 2 + (xx - centre) ** 2 <= (0.35 * px) ** 2
        img[r * px : (r + 1) * px, c * px : (c + 1) * px][disc] = AGENT_COLOUR
        return img


def register() -> None:
    """Register ``mac_core/GridWorld-v0`` with gymnasium (idempotent: a second call does nothing)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="mac_core.model.env:GridWorldEnv")


register()
