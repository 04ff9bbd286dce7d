"""The gymnasium env `mac_core/GridWorld-v0`: registration, check_env, sampling, rendering, determinism."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mac_core.model.env as menv
from mac_core.model.grid import PRESETS, GridSpec
from mac_core.model.mdp import TabularMDP
from mac_core.truth import exact


def make(**kw):
    return gym.make(menv.ENV_ID, **kw)


def test_registered_and_idempotent():
    assert menv.ENV_ID == "mac_core/GridWorld-v0" and menv.ENV_ID in gym.registry
    spec = gym.registry[menv.ENV_ID]
    menv.register()
    menv.register()
    assert gym.registry[menv.ENV_ID] is spec
    assert spec.max_episode_steps is None  # continuing: truncation is left to the user


def test_import_is_light_and_registers():
    code = (
        "import sys, time; sys.modules['streamlit'] = None; sys.modules['pygame'] = None\n"
        "t = time.perf_counter(); import mac_core.model.env; import gymnasium as gym\n"
        "assert 'mac_core/GridWorld-v0' in gym.registry\n"
        "import importlib; importlib.reload(mac_core.model.env)\n"
        "print(time.perf_counter() - t)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) < 5.0  # generous: cold imports of numpy + gymnasium on a busy machine


CASES = {
    "preset": {"map": "paper-6x6"},
    "text": {"map": "S.~\n#H.\n..G", "slip": 0.2, "stick": 0.5},
    "gridspec": {"map": PRESETS["bottleneck"]},
    "taxi": {"mdp": TabularMDP.from_gymnasium(gym.make("Taxi-v4"))},
    "cliff": {"mdp": TabularMDP.from_gymnasium(gym.make("CliffWalking-v1"))},
    "frozenlake": {"mdp": TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"))},
}


@pytest.mark.parametrize("kw", CASES.values(), ids=CASES.keys())
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_check_env(kw, render_mode):
    env = make(render_mode=render_mode, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # check_env reports problems as warnings: none allowed
        check_env(env.unwrapped, skip_render_check=render_mode is None)
    assert env.observation_space.n == env.unwrapped.mdp.n_states
    assert env.action_space.n == env.unwrapped.mdp.n_actions


def test_map_forms_and_parameters():
    assert make().unwrapped.mdp.grid == PRESETS["paper-6x6"]  # the default map
    env = make(map="paper-10x10", slip=0.1, goal_reward=2.0)
    g = env.unwrapped.mdp.grid
    assert g.shape == (10, 10) and g.slip == 0.1 and g.goal_reward == 2.0
    assert make(map="S.\n.G").unwrapped.mdp.grid.rows == ("S.", ".G")
    mdp = TabularMDP.from_grid("maze")
    assert make(mdp=mdp).unwrapped.mdp is mdp


@pytest.mark.parametrize(
    "kw, exc, fragment",
    [
        ({"map": "S#G"}, ValueError, "cannot be reached"),
        ({"map": "paper-6x6", "slip": 2.0}, ValueError, "slip"),
        ({"map": "paper-6x6", "mdp": TabularMDP.from_grid("SG")}, ValueError, "not both"),
        ({"mdp": "SG"}, TypeError, "TabularMDP"),
        ({"map": 3}, TypeError, "preset name"),
        ({"render_mode": "video"}, ValueError, "render_mode"),
    ],
)
def test_bad_arguments(kw, exc, fragment):
    with pytest.raises(exc, match=fragment):
        menv.GridWorldEnv(**kw)
    with pytest.raises(exc, match=fragment), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's own warning about the unknown render mode
        make(**kw)


def _trajectory(env, seed, n=300):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(seed)
    for a in rng.integers(env.action_space.n, size=n):
        obs, r, term, trunc, info = env.step(int(a))
        assert term is False and trunc is False
        out += [obs, r]
    return out


def test_same_seed_same_trajectory():
    env1 = make(map="two-rooms", slip=0.3)
    env2 = make(map="two-rooms", slip=0.3)
    assert _trajectory(env1, 5) == _trajectory(env2, 5)
    assert _trajectory(env1, 5) == _trajectory(env1, 5)  # reset(seed) really reseeds
    assert _trajectory(env1, 5) != _trajectory(env1, 6)


def test_reset_samples_the_initial_distribution():
    env = make(mdp=TabularMDP.from_gymnasium(gym.make("Taxi-v4")))
    starts = {env.reset(seed=s)[0] for s in range(200)}
    support = set(np.flatnonzero(env.unwrapped.mdp.initial > 0).tolist())
    assert starts <= support and len(starts) > 50
    assert make(map="paper-6x6").reset(seed=0)[0] == 0


def test_steps_follow_the_outcome_tables():
    # one slippery+sticky state, many draws: empirical frequencies within 5 standard errors of P
    env = make(map="S.\n~.\n.G", slip=0.4, stick=0.3)
    u = env.unwrapped
    mdp = u.mdp
    s = int(np.flatnonzero((mdp.coords == (1, 0)).all(axis=1))[0])
    env.reset(seed=123)
    n = 20_000
    counts = np.zeros(mdp.n_states)
    for _ in range(n):
        u.state = s
        obs, r, *_ = env.step(4)
        counts[obs] += 1
    p = mdp.P[s, 4]
    assert np.all(np.abs(counts / n - p) <= 5 * np.sqrt(p * (1 - p) / n) + 1e-12)
    assert counts[p == 0].sum() == 0


def test_goal_pays_and_returns_to_start_so_the_average_is_J_star():
    env = make(map="paper-6x6")
    obs, info = env.reset(seed=0)
    assert info == {"cell": (0, 0)}
    total = 0.0
    plan = [2] * 5 + [4] * 5  # down to the bottom row, then right onto the goal
    for _ in range(7):
        for a in plan:
            obs, r, term, trunc, info = env.step(a)
            total += r
        assert obs == 0 and r == 1.0 and info == {"cell": (0, 0)} and not term
    J_star, _ = exact.optimal_average_reward(env.unwrapped.mdp)
    assert total / (7 * len(plan)) == pytest.approx(J_star)


def test_time_limit_is_opt_in():
    env = make(map="paper-6x6", max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def test_invalid_action():
    env = make(map="paper-6x6")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action"):
        env.unwrapped.step(5)


def test_render_ansi():
    env = make(map="S.H\n#.G", render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == "@.H\n#.G\nstate 0\n"
    env.step(4)
    text = env.render()
    assert text.splitlines()[:2] == ["S@H", "#.G"]
    assert "last action 4, reward 0" in text


def test_render_rgb_array():
    env = make(map="S.H\n#~G", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    px = menv.CELL_PX
    assert img.dtype == np.uint8 and img.shape == (2 * px, 3 * px, 3)
    centre = px // 2
    assert tuple(img[centre, centre]) == menv.AGENT_COLOUR  # agent on the start cell
    assert tuple(img[px + centre, centre]) == menv.COLOURS["#"]
    assert tuple(img[px + centre, 2 * px + centre]) == menv.COLOURS["G"]
    assert tuple(img[centre, 2 * px + centre]) == menv.COLOURS["H"]
    env.step(4)
    img2 = env.render()
    assert tuple(img2[centre, px + centre]) == menv.AGENT_COLOUR
    assert tuple(img2[centre, centre]) == menv.COLOURS["S"]


@pytest.mark.parametrize(
    "kw", [CASES["taxi"], CASES["cliff"], CASES["frozenlake"]], ids=["taxi", "cliff", "frozenlake"]
)
def test_render_without_a_grid(kw):
    env = make(render_mode="rgb_array", **kw)
    obs, _ = env.reset(seed=1)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    text = make(render_mode="ansi", **kw)
    text.reset(seed=1)
    assert "@" in text.render() and f"state {obs}" in text.render()


def test_render_without_mode_warns_and_returns_none():
    env = make(map="paper-6x6")
    env.reset(seed=0)
    with pytest.warns(UserWarning):
        assert env.unwrapped.render() is None


def test_gridspec_object_is_used_as_is():
    spec = GridSpec.from_text("S..\n..G", slip=0.5, name="mine")
    env = make(map=spec)
    assert env.unwrapped.mdp.grid is spec and env.unwrapped.mdp.name == "mine"
