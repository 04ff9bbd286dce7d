"""Security: uploads are parsed as text/JSON with size, depth and schema limits, never
evaluated or unpickled; no user input names a path on the server; nothing phones home; the server binds
where the host says."""

from __future__ import annotations

import ast
import pathlib
import tomllib

import pytest

from mac_core import GridError, GridSpec
from mac_core.model.grid import MAX_JSON_DEPTH, json_depth

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOURCES = sorted(
    [
        *ROOT.glob("mac_core/**/*.py"),
        *ROOT.glob("ui/*.py"),
        *ROOT.glob("app_pages/*.py"),
        ROOT / "app.py",
        ROOT / "app_script.py",
    ]
)


def _calls(path):
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Call):
            f = node.func
            yield (f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""), node


def test_no_code_evaluates_or_unpickles_anything():
    banned = {"eval", "exec", "__import__", "load"}  # load: only as pickle.load / np.load
    for path in SOURCES:
        text = path.read_text()
        assert "import pickle" not in text and "import marshal" not in text and "import shelve" not in text, path
        for name, node in _calls(path):
            if name in banned:
                assert name == "load" and not _is_pickle_like(node), f"{path.name}:{node.lineno} calls {name}"


def _is_pickle_like(node) -> bool:
    f = node.func
    return (
        isinstance(f, ast.Attribute)
        and isinstance(f.value, ast.Name)
        and f.value.id in ("pickle", "np", "numpy", "joblib")
    )


def test_pages_open_no_files_and_run_no_commands_from_user_input():
    """The pages and session helpers never open a file or start a process with a name from the user
    (the only process is the fixed numba warm-up; downloads are served from memory)."""
    for path in [*ROOT.glob("app_pages/*.py"), *ROOT.glob("ui/*.py"), ROOT / "app.py", ROOT / "app_script.py"]:
        for name, node in _calls(path):
            if (path.name, ast.unparse(node)) in (
                ("live_chart.py", "(pathlib.Path(__file__).parent / 'live_chart.js').read_text()"),
                ("live_readout.py", "(_HERE / 'live_readout.js').read_text()"),
                ("live_readout.py", "(_HERE / 'live_readout.css').read_text()"),
            ):
                continue  # a component's own script or style, a path fixed beside the module
            assert name not in ("open", "read_text", "read_bytes", "write_text", "unlink", "system"), (
                f"{path.name}:{node.lineno}"
            )
            if name == "Popen":
                assert path.name == "state.py" and "warmup" in ast.unparse(node), ast.unparse(node)


def test_an_upload_name_never_becomes_a_path():
    spec = GridSpec.from_upload("../../etc/passwd.txt", b"S.\n.G\n")
    assert spec.name == "passwd" and spec.rows == ("S.", ".G")
    spec = GridSpec.from_upload("C:\\Windows\\evil.json", b'{"rows": ["S.G"]}')
    assert spec.name == "evil"


@pytest.mark.parametrize(
    "data, match",
    [
        (b"[" * 100_000, "nested 100000 levels"),
        (b'{"rows": ' * 9 + b"1" + b"}" * 9, f"nested 9 levels deep; a grid is at most {MAX_JSON_DEPTH}"),
        (b"x" * 200_001, "limited to 200 kB"),
        (b'{"rows": ["S.G"], "__class__": "os.system"}', "unknown grid field"),
        (b"\x80\x04\x95", "not UTF-8"),
    ],
)
def test_hostile_uploads_are_refused_with_a_reason(data, match):
    with pytest.raises(GridError, match=match):
        GridSpec.from_upload("x.json", data)


def test_json_depth_ignores_brackets_inside_strings():
    assert json_depth('{"rows": ["[[[[", "{{{{"]}') == 2
    assert json_depth('{"a": "\\"[[[["}') == 1
    assert json_depth("[[[]]]") == 3


def test_streamlit_config_keeps_the_server_private_and_quiet():
    cfg = tomllib.loads((ROOT / ".streamlit" / "config.toml").read_text())
    assert cfg["browser"]["gatherUsageStats"] is False
    assert cfg["server"]["address"] == "127.0.0.1"  # a host opens it with --server.address 0.0.0.0
    assert cfg["server"]["maxUploadSize"] <= 1  # MB; MAC Lab's own cap (200 kB) is below it


def test_the_page_icon_is_an_emoji_not_a_fetched_icon():
    """A ':material/...:' page icon makes the browser fetch the favicon from fonts.gstatic.com."""
    assert 'page_icon=":material' not in (ROOT / "app_script.py").read_text()
