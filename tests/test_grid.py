"""GridSpec: parsing, round trips, validation messages, and that the presets are what they claim (docs/design.md §2)."""

import json
import math
from collections import deque

import numpy as np
import pytest

from mac_core.model.grid import ACTION_NAMES, CELL_KINDS, MAX_SIZE, MOVES, PRESETS, GridError, GridSpec, empty_grid
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact


# -- parsing and round trips ------------------------------------------------------------------------
def test_cell_table_and_actions():
    assert set(CELL_KINDS) == set("SG.#H~")
    assert ACTION_NAMES == ("stay", "up", "down", "left", "right")
    assert MOVES == ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))


def test_from_text_ignores_blank_lines_and_indentation_and_reads_F_as_free():
    g = GridSpec.from_text("\n\n   SFF\n\n   .HG  \n")
    assert g.rows == ("S..", ".HG")
    assert g.shape == (2, 3)
    assert g.start == (0, 0)
    assert g.find("G") == [(1, 2)]


def test_rows_given_as_one_string_are_split_into_lines():
    # tuple("S.G") would silently make three one-cell rows
    assert GridSpec("S.\n.G").rows == ("S.", ".G")
    assert GridSpec(("SFFG",)).rows == ("S..G",)


def test_defaults_are_documented_values():
    g = GridSpec.from_text("SG")
    assert (g.slip, g.goal_reward, g.trap_reward, g.stick) == (0.0, 1.0, -1.0, 0.9)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_text_and_json_round_trip_presets(name):
    g = PRESETS[name]
    assert (
        GridSpec.from_text(
            g.to_text(), slip=g.slip, goal_reward=g.goal_reward, trap_reward=g.trap_reward, stick=g.stick
        )
        == g
    )
    back = GridSpec.from_json(g.to_json())
    assert back == g and back.name == g.name


def test_json_round_trip_keeps_every_parameter():
    g = GridSpec.from_text("S.~\n#HG", slip=0.25, goal_reward=3, trap_reward=-2.5, stick=0.3, name="x")
    back = GridSpec.from_json(g.to_json())
    assert back == g
    assert (back.slip, back.goal_reward, back.trap_reward, back.stick, back.name) == (0.25, 3.0, -2.5, 0.3, "x")


def test_numpy_numbers_are_accepted_and_stored_as_float():
    g = GridSpec.from_text("SG", slip=np.float32(0.5), goal_reward=np.int64(2))
    assert type(g.slip) is float and type(g.goal_reward) is float
    assert GridSpec.from_json(g.to_json()) == g


# -- validation: every invalid map names its problem ---------------------------------------------------
INVALID = [
    ("no start", "...\n..G", {}, ["no start"]),
    ("several starts", "S.S\n..G", {}, ["several starts", "(row 0, column 0)", "(row 0, column 2)"]),
    ("no goal", "S..\n...", {}, ["no goal"]),
    ("goal behind wall", "S#G", {}, ["cannot be reached", "(row 0, column 0)"]),
    ("goal behind traps", "S.\nHH\n.G", {}, ["cannot be reached", "walls or traps"]),
    ("goal walled in", "S...\n..##\n..#G", {}, ["cannot be reached"]),
    ("ragged", "S..\n.G", {}, ["ragged", "row 1 has 2 cells", "row 0 has 3"]),
    ("unknown char", "S.x\n..G", {}, ["unknown character 'x'", "row 0, column 2"]),
    ("unknown char later", "S..\n..G\n.?.", {}, ["unknown character '?'", "row 2, column 1"]),
    ("inner space", "S . G", {}, ["unknown character ' '", "row 0, column 1"]),
    ("empty", "", {}, ["empty"]),
    ("blank", "  \n\n \t ", {}, ["empty"]),
    ("too wide", "S" + "." * MAX_SIZE + "G", {}, ["1×62", "60×60"]),
    ("too tall", "\n".join(["S"] + ["."] * MAX_SIZE + ["G"]), {}, ["62×1", "60×60"]),
    ("slip negative", "SG", {"slip": -0.1}, ["slip", "[0.0, 1.0]", "-0.1"]),
    ("slip above one", "SG", {"slip": 1.5}, ["slip", "1.5"]),
    ("slip nan", "SG", {"slip": float("nan")}, ["slip", "nan"]),
    ("slip text", "SG", {"slip": "0.1"}, ["slip must be a number"]),
    ("slip bool", "SG", {"slip": True}, ["slip must be a number"]),
    ("stick one", "S~G", {"stick": 1.0}, ["stick", "[0.0, 1.0)"]),
    ("stick negative", "S~G", {"stick": -0.5}, ["stick"]),
    ("goal reward big", "SG", {"goal_reward": 101}, ["goal_reward", "[-100.0, 100.0]", "101"]),
    ("goal reward inf", "SG", {"goal_reward": math.inf}, ["goal_reward", "inf"]),
    ("trap reward small", "SG", {"trap_reward": -101}, ["trap_reward", "-101"]),
]


@pytest.mark.parametrize("text, params, fragments", [c[1:] for c in INVALID], ids=[c[0] for c in INVALID])
def test_invalid_map_gives_clear_message(text, params, fragments):
    with pytest.raises(GridError) as info:
        GridSpec.from_text(text, **params)
    for f in fragments:
        assert f in str(info.value), (f, str(info.value))


def test_grid_error_is_a_value_error():
    assert issubclass(GridError, ValueError)


def test_size_cap_is_inclusive():
    rows = ["." * MAX_SIZE for _ in range(MAX_SIZE)]
    rows[0] = "S" + rows[0][1:]
    rows[-1] = rows[-1][:-1] + "G"
    assert GridSpec.from_text("\n".join(rows)).shape == (MAX_SIZE, MAX_SIZE)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("{", "not valid JSON"),
        ("[1, 2]", "needs a 'rows' list"),
        ('{"rows": ["SG"], "colour": 1}', "unknown grid field(s): colour"),
        ('{"rows": [1, 2]}', "'rows' must be a list of strings"),
        ('{"rows": ["SG"], "slip": "high"}', "slip must be a number"),
        ('{"rows": ["S#G"]}', "cannot be reached"),
    ],
)
def test_invalid_json(text, fragment):
    with pytest.raises(GridError, match=None) as info:
        GridSpec.from_json(text)
    assert fragment in str(info.value)


def test_json_rows_may_be_one_string():
    assert GridSpec.from_json('{"rows": "S.\\n.G"}').rows == ("S.", ".G")


def test_with_cell():
    g = PRESETS["paper-6x6"]
    h = g.with_cell(2, 3, "#")
    assert h.rows[2][3] == "#" and g.rows[2][3] == "." and h.name == g.name
    assert g.with_cell(1, 1, "F").rows[1][1] == "."
    with pytest.raises(GridError, match=r"cell \(row 6, column 0\) is outside the 6×6 grid"):
        g.with_cell(6, 0, "#")
    with pytest.raises(GridError, match="outside"):
        g.with_cell(-1, 0, "#")
    with pytest.raises(GridError, match="one character"):
        g.with_cell(0, 1, "##")
    with pytest.raises(GridError, match="unknown character 'x' at row 0, column 1"):
        g.with_cell(0, 1, "x")
    with pytest.raises(GridError, match="several starts"):
        g.with_cell(3, 3, "S")
    blocked = GridSpec.from_text("S.\n.G").with_cell(0, 1, "#")
    with pytest.raises(GridError, match="cannot be reached"):
        blocked.with_cell(1, 0, "#")


def test_empty_grid():
    g = empty_grid(4, 7)
    assert g.shape == (4, 7) and g.start == (0, 0) and g.find("G") == [(3, 6)]
    assert g.shortest_path() == 3 + 6
    assert empty_grid(1, 2).rows == ("SG",)
    for bad in [(0, 3), (1, 1), (61, 2), (2, 61)]:
        with pytest.raises(GridError):
            empty_grid(*bad)


ODD_BUT_VALID = {
    "one row": "SG",
    "one column": "S\n.\nG",
    "goal next to start": "SG..\n....",
    "several goals": "G.S.G",
    "trap next to start": "SH\n.G",
    "walled-in pocket": "S..#.\n...##\n....G",
    "pocket with a trap": "S.#H\n..##\n...G",
    "sticky everywhere": "S~~\n~~~\n~~G",
    "wall border": "#####\n#S..#\n#..G#\n#####",
}


@pytest.mark.parametrize("text", ODD_BUT_VALID.values(), ids=ODD_BUT_VALID.keys())
def test_odd_but_valid_maps_build_and_exact_functions_work(text):
    g = GridSpec.from_text(text, slip=0.1)
    mdp = TabularMDP.from_grid(g)
    pi = exact.uniform_policy(mdp)
    d = exact.stationary_distribution(mdp, pi)
    assert np.isclose(d.sum(), 1.0) and np.all(d >= 0) and np.all(d[~mdp.reachable] == 0)
    J = exact.average_reward(mdp, pi)
    J_star, policy = exact.optimal_average_reward(mdp)
    assert J <= J_star + 1e-12 and np.isclose(exact.average_reward(mdp, policy), J_star, rtol=1e-9, atol=1e-12)
    assert exact.mixing_time(mdp, pi) is not None
    theta = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions))
    assert np.all(np.isfinite(exact.policy_gradient(mdp, theta)))


def test_walled_in_pocket_is_a_state_that_is_never_reached():
    mdp = TabularMDP.from_grid("S..#.\n...##\n....G")
    pocket = [s for s, rc in enumerate(mdp.coords.tolist()) if rc == [0, 4]]
    assert len(pocket) == 1
    assert not mdp.reachable[pocket[0]]
    assert exact.stationary_distribution(mdp, exact.uniform_policy(mdp))[pocket[0]] == 0.0


# -- the presets are what they claim ------------------------------------------------------------------
def _components(rows, blocked=frozenset()):
    """Connected components of the non-wall cells (4-neighbour), ignoring the cells in `blocked`."""
    cells = {(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch != "#" and (r, c) not in blocked}
    comps, seen = [], set()
    for cell in sorted(cells):
        if cell in seen:
            continue
        comp, queue = set(), deque([cell])
        seen.add(cell)
        while queue:
            r, c = queue.popleft()
            comp.add((r, c))
            for dr, dc in MOVES[1:]:
                nb = (r + dr, c + dc)
                if nb in cells and nb not in seen:
                    seen.add(nb)
                    queue.append(nb)
        comps.append(comp)
    return comps


def _count_shortest_paths(rows):
    n_r, n_c = len(rows), len(rows[0])
    start = next((r, c) for r in range(n_r) for c in range(n_c) if rows[r][c] == "S")
    dist, ways, queue = {start: 0}, {start: 1}, deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES[1:]:
            rr, cc = r + dr, c + dc
            if 0 <= rr < n_r and 0 <= cc < n_c and rows[rr][cc] not in "#H":
                if (rr, cc) not in dist:
                    dist[(rr, cc)] = dist[(r, c)] + 1
                    ways[(rr, cc)] = 0
                    if rows[rr][cc] != "G":
                        queue.append((rr, cc))
                if dist[(rr, cc)] == dist[(r, c)] + 1:
                    ways[(rr, cc)] += ways[(r, c)]
    goal = next((r, c) for r in range(n_r) for c in range(n_c) if rows[r][c] == "G")
    return dist[goal], ways[goal]


def test_presets_listed():
    assert set(PRESETS) == {
        "paper-6x6",
        "paper-10x10",
        "two-rooms",
        "four-rooms",
        "maze",
        "bottleneck",
        "frozenlake-4x4",
        "frozenlake-8x8",
    }
    for name, g in PRESETS.items():
        assert g.name == name


def test_paper_presets_are_the_papers_grids():
    for n in (6, 10):
        g = PRESETS[f"paper-{n}x{n}"]
        assert g == empty_grid(n)
        assert g.start == (0, 0) and g.find("G") == [(n - 1, n - 1)] and not g.find("#")
        assert g.slip == 0.0 and g.shortest_path() == 2 * (n - 1)


def _doors(rows):
    """Free cells with walls (or the border) on two opposite sides: the openings in a wall."""

    def wall(r, c):
        return not (0 <= r < len(rows) and 0 <= c < len(rows[0])) or rows[r][c] == "#"

    free = [(r, c) for r, row in enumerate(rows) for c, ch in enumerate(row) if ch != "#"]
    return {(r, c) for r, c in free if (wall(r - 1, c) and wall(r + 1, c)) or (wall(r, c - 1) and wall(r, c + 1))}


def test_two_rooms_has_exactly_one_door():
    rows = PRESETS["two-rooms"].rows
    assert len(_components(rows)) == 1
    doors = _doors(rows)
    assert doors == {(2, 4)}
    rooms = _components(rows, blocked=doors)
    assert sorted(len(r) for r in rooms) == [20, 20]


def test_four_rooms_has_four_rooms_and_four_doors():
    rows = PRESETS["four-rooms"].rows
    doors = _doors(rows)
    assert len(doors) == 4
    rooms = _components(rows, blocked=doors)
    assert len(rooms) == 4 and all(len(room) == 25 for room in rooms)
    for door in doors:  # every door matters for connectivity of the rooms, but no single one is needed to solve
        assert len(_components(rows, blocked=doors - {door})) == 3
        assert PRESETS["four-rooms"].with_cell(*door, "#").shortest_path() is not None


def test_maze_is_solvable_and_has_no_pockets():
    g = PRESETS["maze"]
    assert _count_shortest_paths(g.rows) == (26, 2)  # two 26-step routes
    assert g.shortest_path() == 26
    assert len(_components(g.rows)) == 1
    assert TabularMDP.from_grid(g).reachable.sum() == g.to_text().count(".") + 1  # free cells + start


def test_bottleneck_mixes_markedly_slower_than_an_open_grid_of_the_same_size():
    bottle = TabularMDP.from_grid(PRESETS["bottleneck"])
    open_grid = TabularMDP.from_grid(empty_grid(10))
    assert bottle.reachable.sum() >= open_grid.reachable.sum()  # 100 vs 99 occupiable states
    tau_b = exact.mixing_time(bottle, exact.uniform_policy(bottle))
    tau_o = exact.mixing_time(open_grid, exact.uniform_policy(open_grid))
    assert (tau_b, tau_o) == (242, 64)
    assert tau_b >= 3 * tau_o
    # the only way across is the corridor through the sticky cell
    assert PRESETS["bottleneck"].with_cell(6, 8, ".").shortest_path() == 28
    with pytest.raises(GridError, match="cannot be reached"):
        PRESETS["bottleneck"].with_cell(6, 8, "#")


def test_frozenlake_presets_are_gymnasiums_maps():
    from gymnasium.envs.toy_text.frozen_lake import MAPS

    for key, name in (("4x4", "frozenlake-4x4"), ("8x8", "frozenlake-8x8")):
        g = PRESETS[name]
        assert g.rows == GridSpec.from_text("\n".join(MAPS[key])).rows
        assert g.trap_reward == 0.0 and g.goal_reward == 1.0 and g.slip == 0.0


@pytest.mark.parametrize(
    "name, path",
    [
        ("paper-6x6", 10),
        ("paper-10x10", 18),
        ("two-rooms", 12),
        ("four-rooms", 20),
        ("frozenlake-4x4", 6),
        ("frozenlake-8x8", 14),
        ("bottleneck", 28),
    ],
)
def test_shortest_paths(name, path):
    assert PRESETS[name].shortest_path() == path


@pytest.mark.parametrize("name", [5, ["a"], {"x": 1}])
def test_non_text_name_is_a_clear_error(name):
    with pytest.raises(GridError, match="name must be text"):
        GridSpec.from_json(json.dumps({"rows": ["SG"], "name": name}))


def test_from_upload_reads_text_and_json_and_refuses_garbage():
    spec = GridSpec.from_upload("my.txt", b"S.\n.G\n", slip=0.2)
    assert spec.rows == ("S.", ".G") and spec.slip == 0.2 and spec.name == "my"
    assert GridSpec.from_upload("x.json", PRESETS["maze"].to_json().encode()) == PRESETS["maze"]
    with pytest.raises(GridError, match="not UTF-8"):
        GridSpec.from_upload("a.txt", b"\xff\xfe\x00S")
    with pytest.raises(GridError, match="kB"):
        GridSpec.from_upload("a.txt", b"." * 300_000)
    with pytest.raises(GridError, match="not valid JSON"):
        GridSpec.from_upload("a.json", b"{nope")
