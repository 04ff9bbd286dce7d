"""The layout docs/design.md §1 draws: sub-packages that import one way, and every module named there."""

import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
CORE = ROOT / "mac_core"

# From the model up. presentation and serving stand side by side: neither may import the other.
LAYERS = {
    "field_help": 0,
    "glossary": 0,
    "model": 1,
    "truth": 2,
    "learning": 3,
    "experiments": 4,
    "presentation": 5,
    "serving": 5,
}


def imported_parts(path: pathlib.Path, part: str) -> list[tuple[int, str]]:
    """(line, the top part of mac_core) for every import of mac_core in a module of `part`, wherever it stands."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                out.append((node.lineno, part))
            elif node.level > 1:
                out.append((node.lineno, "a relative import past its own sub-package"))
            elif node.module == "mac_core":
                out += [(node.lineno, a.name) for a in node.names]
            elif node.module and node.module.startswith("mac_core."):
                out.append((node.lineno, node.module.split(".")[1]))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")[1]) for a in node.names if a.name.startswith("mac_core.")]
    return out


def upward_imports(root: pathlib.Path = CORE) -> list[str]:
    bad = []
    for path in sorted(root.rglob("*.py")):
        part = path.relative_to(root).parts[0].removesuffix(".py")
        if part not in LAYERS:
            continue  # the package's face, the CLI and bench sit above every part
        for line, target in imported_parts(path, part):
            if target != part and not (target in LAYERS and LAYERS[target] < LAYERS[part]):
                bad.append(f"{path.relative_to(root)}:{line}: {part} imports {target}")
    return bad


def test_sub_packages_import_one_way():
    assert upward_imports() == []


def test_an_upward_or_sideways_import_is_caught(tmp_path):
    for part, source in {
        "truth": "def f():\n    from mac_core.presentation.figures import COLORS\n",
        "serving": "from mac_core import presentation\n",
        "model": "from mac_core.learning.config import TrainConfig\n",
    }.items():
        (tmp_path / part).mkdir()
        (tmp_path / part / "planted.py").write_text(source)
    assert sorted(upward_imports(tmp_path)) == [
        "model/planted.py:1: model imports learning",
        "serving/planted.py:1: serving imports presentation",
        "truth/planted.py:2: truth imports presentation",
    ]


def test_every_module_is_in_the_design_layout():
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    section = text[text.index("## 1. Layout") : text.index("## 2.")]
    drawn, folder = set(), ""
    for line in section.splitlines():
        m = re.match(r"^  (\s*)([\w.]+/?)\s", line + " ")
        if not m:
            continue
        name = m.group(2)
        if len(m.group(1)) == 0:
            folder = name if name.endswith("/") else ""
            if not name.endswith("/"):
                drawn.add(name)
        elif name.endswith(".py"):
            drawn.add(folder + name)
    modules = {str(p.relative_to(CORE)) for p in CORE.rglob("*.py") if p.name != "__init__.py" or p.parent == CORE}
    assert modules - drawn == set(), "modules missing from docs/design.md §1"
    assert {d for d in drawn if d.endswith(".py")} - modules == set(), "docs/design.md §1 names modules that are gone"
