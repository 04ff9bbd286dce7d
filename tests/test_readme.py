"""README.md's python examples run as written, and the values their comments give are what they return."""

import ast
import math
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
NUMBER = re.compile(r"^[\d.\s/*+-]+$")


def python_blocks(text: str) -> list[str]:
    return FENCE.findall(text)


def claimed_values(block: str) -> list[tuple[int, str, str]]:
    """(line, expression, the value its comment claims) for each line that is an expression alone followed by
    `# VALUE`, VALUE a number or arithmetic on numbers (`1 / 18`), possibly ending in "..." (a prefix)."""
    out = []
    for i, line in enumerate(block.splitlines(), 1):
        code, sep, comment = line.partition("  # ")
        claim = comment.strip()
        if not sep or not NUMBER.match(claim.removesuffix("...")):
            continue
        tree = ast.parse(code)
        if len(tree.body) == 1 and isinstance(tree.body[0], ast.Expr):
            out.append((i, code.strip(), claim))
    return out


def holds(value, claim: str) -> bool:
    if claim.endswith("..."):
        digits = claim.removesuffix("...")
        return f"{value:.{len(digits.split('.')[-1]) + 6}f}".startswith(digits)
    expected = eval(claim, {"__builtins__": {}})  # only numbers and arithmetic: NUMBER matched it
    return value == expected if isinstance(expected, int) else math.isclose(value, expected, rel_tol=1e-9)


def run_blocks(blocks: list[str], cwd: pathlib.Path) -> list[str]:
    """Run `blocks` in order in one namespace (in `cwd`, where they may write files); the claims that fail."""
    namespace: dict = {"__name__": "readme"}
    wrong = []
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(cwd)
        for n, block in enumerate(blocks, 1):
            exec(compile(block, f"README.md python block {n}", "exec"), namespace)
            for line, expr, claim in claimed_values(block):
                value = eval(expr, namespace)
                if not holds(value, claim):
                    wrong.append(f"block {n} line {line}: {expr} is {value!r}, the comment says {claim}")
    return wrong


def test_readme_python_blocks_run_and_their_comments_hold(tmp_path):
    blocks = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert blocks, "README.md has no python block"
    assert sum(len(claimed_values(b)) for b in blocks) >= 3  # the exact values it quotes are checked
    assert run_blocks(blocks, tmp_path) == []
    assert (tmp_path / "runs.csv").is_file()


def test_a_wrong_claim_or_a_broken_example_is_caught(tmp_path):
    good = "from mac_core import PRESETS, TabularMDP, exact\nmdp = TabularMDP.from_grid(PRESETS['paper-10x10'])\n"
    claims = {
        "exact.mixing_time(mdp, exact.uniform_policy(mdp))  # 65\n": "is 64, the comment says 65",
        "exact.optimal_average_reward(mdp)[0]  # 1 / 19\n": "the comment says 1 / 19",
        "exact.average_reward(mdp, exact.uniform_policy(mdp))  # 0.0013282...\n": "says 0.0013282...",
    }
    for line, message in claims.items():
        (wrong,) = run_blocks([good + line], tmp_path)
        assert message in wrong
    assert run_blocks([good + "exact.average_reward(mdp, exact.uniform_policy(mdp))  # 0.0013281...\n"], tmp_path) == []
    with pytest.raises(AttributeError):
        run_blocks([good + "exact.no_such_function(mdp)\n"], tmp_path)


def test_readme_stays_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 150
