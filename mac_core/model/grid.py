"""Grid-world maps: text <-> `GridSpec`, validation with clear messages, presets.

Cell kinds (one table, used by the parser, the MDP builder, the UI and the docs):

| char      | kind    | meaning                                                                  |
|-----------|---------|--------------------------------------------------------------------------|
| `S`       | start   | where the agent starts, and where it returns after a goal or a trap      |
| `G`       | goal    | the step that lands here earns `goal_reward` and returns the agent to S  |
| `.` / `F` | free    | an ordinary cell (`F` is FrozenLake's spelling; read as `.`)             |
| `#`       | wall    | not a state; moving into it (or off the border) keeps the agent in place |
| `H`       | trap    | the step that lands here earns `trap_reward` and returns the agent to S  |
| `~`       | sticky  | a move out of this cell fails (agent stays) with probability `stick`     |

The task is continuing (average reward): there are no episodes, the goal and traps send the agent back
to the start (docs/design.md §2, and what the paper's code does with `reset_to_start`).
"""

from __future__ import annotations

import json
import numbers
from collections import deque
from dataclasses import asdict, dataclass, field, replace

MAX_SIZE = 60
"""Largest number of rows or columns a grid may have."""
PARAM_RANGES = {"slip": (0.0, 1.0), "stick": (0.0, 1.0), "goal_reward": (-100.0, 100.0), "trap_reward": (-100.0, 100.0)}
"""[smallest, largest] of each number of a grid's dynamics and rewards (`stick` stays below 1); the
validation and the Grid builder's boxes read these."""
MAX_UPLOAD_BYTES = 200_000
"""Largest uploaded map or grid file (a host may lower it: `limits.Limits.upload_kb`)."""
MAX_JSON_DEPTH = 8
"""Deepest nesting of brackets a grid JSON may have (a grid needs 2: {"rows": [...]})."""

CELL_KINDS = {
    "S": "start",
    "G": "goal",
    ".": "free",
    "#": "wall",
    "H": "trap",
    "~": "sticky",
}
"""Canonical cell characters and their kind names."""

ALIASES = {"F": "."}
"""Other spellings accepted on input (FrozenLake's `F` for a free cell)."""

# Action order of the paper: 0 stay, 1 up, 2 down, 3 left, 4 right, as (d_row, d_col).
MOVES = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
ACTION_NAMES = ("stay", "up", "down", "left", "right")


class GridError(ValueError):
    """A map or a grid parameter is invalid; the message says what and where (row and column counted from 0,
    as on the grid figures' axes: row 0 is the top row)."""


@dataclass(frozen=True)
class GridSpec:
    """A grid world: the map plus the parameters of its dynamics and rewards."""

    rows: tuple[str, ...]
    """The map, one string per row, using the characters of `CELL_KINDS` (validated)."""
    slip: float = 0.0
    """Probability in [0, 1] that the chosen action is replaced by a uniformly random one (of all five)."""
    goal_reward: float = 1.0
    """Reward for the step that lands on the goal, in [-100, 100]; the agent then returns to the start."""
    trap_reward: float = -1.0
    """Reward for the step that lands on a trap `H`, in [-100, 100]; the agent then returns to the start."""
    stick: float = 0.9
    """Probability in [0, 1) that a move out of a sticky cell `~` fails and the agent stays."""
    name: str = field(default="", compare=False)
    """A label for display only."""

    def __post_init__(self):
        rows = self.rows
        if isinstance(rows, str):  # a whole map as one string: split it into lines (tuple("S.G") would not)
            rows = [line.strip() for line in rows.strip().splitlines() if line.strip()]
        rows = tuple(rows)
        if all(isinstance(r, str) for r in rows):
            rows = tuple("".join(ALIASES.get(c, c) for c in r) for r in rows)
        object.__setattr__(self, "rows", rows)
        if self.name is None:
            object.__setattr__(self, "name", "")
        if not isinstance(self.name, str):
            raise GridError(f"name must be text, got {self.name!r}")
        _validate(self)
        for k in ("slip", "goal_reward", "trap_reward", "stick"):  # numpy scalars -> float, so JSON works
            object.__setattr__(self, k, float(getattr(self, k)))

    # -- text and JSON -------------------------------------------------------------------------
    @classmethod
    def from_text(cls, text: str, **params) -> GridSpec:
        """Parse a text map (one row a line; blank lines and surrounding spaces ignored)."""
        if not isinstance(text, str):
            raise GridError("the map must be text")
        lines = [line.strip() for line in text.strip().splitlines()]
        lines = [line for line in lines if line]
        if not lines:
            raise GridError("the map is empty: write one row of cells per line, e.g. 'S..' and '..G'")
        lines = ["".join(ALIASES.get(c, c) for c in line) for line in lines]
        return cls(rows=tuple(lines), **params)

    def to_text(self) -> str:
        """The map as text (canonical characters: `F` comes back as `.`); `from_text` reads it back."""
        return "\n".join(self.rows)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rows"] = list(self.rows)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> GridSpec:
        if isinstance(d, dict) and "rows" not in d and isinstance(d.get("map"), (str, dict)):
            raise GridError(
                "this is a training config (as the Train page downloads it), not a grid; "
                "a grid JSON has a 'rows' list (download one here with ⬇ Grid (.json))"
            )
        if not isinstance(d, dict) or "rows" not in d:
            raise GridError('a grid JSON object needs a \'rows\' list, e.g. {"rows": ["S..", "..G"]}')
        known = {"rows", "slip", "goal_reward", "trap_reward", "stick", "name"}
        unknown = sorted(set(d) - known)
        if unknown:
            raise GridError(f"unknown grid field(s): {', '.join(unknown)}")
        rows = d["rows"]
        if isinstance(rows, str):
            rows = rows.splitlines()
        if not isinstance(rows, (list, tuple)) or not all(isinstance(r, str) for r in rows):
            raise GridError("'rows' must be a list of strings")
        params = {k: d[k] for k in known - {"rows"} if k in d}
        for k in ("slip", "goal_reward", "trap_reward", "stick"):
            if k in params and (isinstance(params[k], bool) or not isinstance(params[k], (int, float))):
                raise GridError(f"{k} must be a number, got {params[k]!r}")
        return cls.from_text("\n".join(rows), **params)

    @classmethod
    def from_upload(cls, filename: str, data: bytes, max_bytes: int = MAX_UPLOAD_BYTES, **params) -> GridSpec:
        """A grid from an uploaded file: JSON (by extension or a leading "{") or a text map; `params`
        (slip, rewards, ...) apply to a text map. Parsed as text only (never evaluated or unpickled), at
        most `max_bytes` long; too big, not UTF-8, nested too deep or invalid: a clear GridError."""
        if not isinstance(data, bytes):
            raise GridError("the upload must be a file of bytes")
        if len(data) > max_bytes:
            raise GridError(
                f"the file is {len(data) / 1000:,.1f} kB; uploads are limited to {max_bytes / 1000:,.0f} kB "
                f"(a {MAX_SIZE}×{MAX_SIZE} map is {(MAX_SIZE + 1) * MAX_SIZE / 1000:.1f} kB)"
            )
        if not data.strip():
            raise GridError("the file is empty: upload a .txt map (one row of cells per line) or a .json grid")
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise GridError("the file is not UTF-8 text; upload a .txt map or a .json grid") from None
        stem = str(filename).replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0] or "uploaded"
        if str(filename).lower().endswith(".json") or text.lstrip()[:1] in ("{", "["):
            spec = cls.from_json(text)
            return spec if spec.name else replace(spec, name=stem)
        return cls.from_text(text, **{**params, "name": stem})

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_json(cls, text: str) -> GridSpec:
        """A grid from JSON text (as `to_json` writes it); nesting deeper than MAX_JSON_DEPTH is refused
        before parsing, so a hostile text cannot exhaust the parser."""
        if not isinstance(text, str):
            raise GridError("a grid JSON must be text")
        depth = json_depth(text)
        if depth > MAX_JSON_DEPTH:
            raise GridError(
                f"the JSON is nested {depth} levels deep; a grid is at most {MAX_JSON_DEPTH} "
                '(it looks like {"rows": ["S..", "..G"], "slip": 0.1})'
            )
        try:
            d = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as e:
            raise GridError(f"not valid JSON: {e}") from None
        return cls.from_dict(d)

    # -- geometry ------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), len(self.rows[0])

    def cell(self, r: int, c: int) -> str:
        return self.rows[r][c]

    def find(self, char: str) -> list[tuple[int, int]]:
        return [(r, c) for r, row in enumerate(self.rows) for c, ch in enumerate(row) if ch == char]

    @property
    def start(self) -> tuple[int, int]:
        return self.find("S")[0]

    def with_cell(self, r: int, c: int, char: str) -> GridSpec:
        """A copy with cell (r, c) (0-based) set to `char` (validated like any grid)."""
        n_r, n_c = self.shape
        if not (0 <= r < n_r and 0 <= c < n_c):
            raise GridError(f"cell (row {r}, column {c}) is outside the {n_r}×{n_c} grid")
        if not isinstance(char, str) or len(char) != 1:
            raise GridError(f"a cell is one character, got {char!r}")
        char = ALIASES.get(char, char)
        rows = list(self.rows)
        rows[r] = rows[r][:c] + char + rows[r][c + 1 :]
        return replace(self, rows=tuple(rows))

    def shortest_path(self) -> int | None:
        """Fewest steps from S to the goal avoiding walls and traps (None if there is no path)."""
        return _bfs(self.rows)


def json_depth(text: str) -> int:
    """Deepest nesting of [ and { in a JSON text, outside strings, found without parsing it."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _bfs(rows) -> int | None:
    n_r, n_c = len(rows), len(rows[0])
    start = next((r, c) for r in range(n_r) for c in range(n_c) if rows[r][c] == "S")
    dist = {start: 0}
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES[1:]:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < n_r and 0 <= cc < n_c) or (rr, cc) in dist:
                continue
            ch = rows[rr][cc]
            if ch == "G":
                return dist[(r, c)] + 1
            if ch in "#H":
                continue
            dist[(rr, cc)] = dist[(r, c)] + 1
            queue.append((rr, cc))
    return None


def _check_number(name, value, lo, hi, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise GridError(f"{name} must be a number, got {value!r}")
    if value != value or not (lo <= value <= hi) or (hi_open and value >= hi):
        bound = f"[{lo}, {hi})" if hi_open else f"[{lo}, {hi}]"
        raise GridError(f"{name} must be in {bound}, got {value!r}")


def _validate(spec: GridSpec) -> None:
    rows = spec.rows
    if not all(isinstance(r, str) for r in rows):
        raise GridError("the map's rows must be strings (one per row)")
    if not rows or not any(rows):
        raise GridError("the map is empty: write one row of cells per line, e.g. 'S..' and '..G'")
    width = len(rows[0])
    for i, row in enumerate(rows):
        if len(row) != width:
            raise GridError(
                f"ragged rows: row {i} has {len(row)} cells but row 0 has {width}; every row must have the same length"
            )
    if len(rows) > MAX_SIZE or width > MAX_SIZE:
        raise GridError(f"the grid is {len(rows)}×{width}; the largest allowed is {MAX_SIZE}×{MAX_SIZE}")
    for i, row in enumerate(rows):
        for j, ch in enumerate(row):
            if ch not in CELL_KINDS:
                allowed = " ".join(f"'{k}' {v}" for k, v in CELL_KINDS.items())
                raise GridError(f"unknown character {ch!r} at row {i}, column {j}; allowed: {allowed}")
    starts = spec.find("S")
    if not starts:
        raise GridError("no start: put one 'S' on the map")
    if len(starts) > 1:
        where = ", ".join(f"(row {r}, column {c})" for r, c in starts)
        raise GridError(f"several starts at {where}; the map needs exactly one 'S'")
    if not spec.find("G"):
        raise GridError("no goal: put at least one 'G' on the map")
    for name, (lo, hi) in PARAM_RANGES.items():
        _check_number(name, getattr(spec, name), lo, hi, hi_open=name == "stick")
    if _bfs(rows) is None:
        r, c = starts[0]
        raise GridError(
            f"the goal cannot be reached from the start (row {r}, column {c}) without crossing walls or traps"
        )


def empty_grid(n_rows: int, n_cols: int | None = None) -> GridSpec:
    """An open grid with the start top-left and the goal bottom-right (the paper's layout)."""
    n_cols = n_rows if n_cols is None else n_cols
    if not (1 <= n_rows <= MAX_SIZE and 1 <= n_cols <= MAX_SIZE) or n_rows * n_cols < 2:
        raise GridError(f"a grid needs 1..{MAX_SIZE} rows and columns and at least two cells")
    rows = [["."] * n_cols for _ in range(n_rows)]
    rows[0][0] = "S"
    rows[-1][-1] = "G"
    return GridSpec(rows=tuple("".join(r) for r in rows), name=f"{n_rows}x{n_cols}")


def _preset(name, text, **params):
    return GridSpec.from_text(text, name=name, **params)


PRESETS: dict[str, GridSpec] = {
    "paper-6x6": replace(empty_grid(6), name="paper-6x6"),
    "paper-10x10": replace(empty_grid(10), name="paper-10x10"),
    "two-rooms": _preset(
        "two-rooms",
        """
        S...#....
        ....#....
        .........
        ....#....
        ....#...G
        """,
    ),
    "four-rooms": _preset(
        "four-rooms",
        """
        S....#.....
        .....#.....
        ...........
        .....#.....
        .....#.....
        ##.####.###
        .....#.....
        .....#.....
        ...........
        .....#.....
        .....#....G
        """,
    ),
    "maze": _preset(
        "maze",
        """
        S.#.....#.
        .##.###.#.
        ....#...#.
        ###.#.###.
        ....#.....
        .####.###.
        .#....#...
        .#.####.##
        ...#......
        ##...###.G
        """,
    ),
    # Two 7×7 rooms joined only by a 3-cell corridor along the bottom (its middle cell sticky), start and
    # goal in the top corners, far from the corridor. Uniform policy: τ_mix = 242, against 64 for the open
    # 10×10 with the same 100 states (tests/test_grid.py checks the ratio). J* = 1/29: the 28-step path
    # plus stick/(1 − stick) = 1 expected extra step on the sticky cell.
    "bottleneck": _preset(
        "bottleneck",
        """
        S......###......G
        .......###.......
        .......###.......
        .......###.......
        .......###.......
        .......###.......
        ........~........
        """,
        stick=0.5,
    ),
    "frozenlake-4x4": _preset("frozenlake-4x4", "SFFF\nFHFH\nFFFH\nHFFG", trap_reward=0.0),
    "frozenlake-8x8": _preset(
        "frozenlake-8x8",
        """
        SFFFFFFF
        FFFFFFFF
        FFFHFFFF
        FFFFFHFF
        FFFHFFFF
        FHHFFFHF
        FHFFHFHF
        FFFHFFFG
        """,
        trap_reward=0.0,
    ),
}
"""Named grids. `paper-6x6` / `paper-10x10` are exactly the paper's experiment (start top-left, goal
bottom-right, no walls, no slip); `two-rooms` has one door, `four-rooms` four; the `maze` is solvable in
26 steps; `bottleneck` mixes slowly (above); the FrozenLake maps are gymnasium's `desc` (holes give 0,
as there; no slip, i.e. `is_slippery=False`, and the paper's five actions instead of FrozenLake's four)."""
