"""Hosting defaults: .streamlit/config.toml sends no usage statistics and hides the Deploy button; the README
says which Python and how to make a venv. (The browser tests start the app from this folder, so they run with
these settings; tests/e2e/test_projector_browser.py checks there is no Deploy button on the page.)"""

import pathlib
import tomllib

import streamlit

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_streamlit_config_hosting_defaults():
    cfg = tomllib.loads((ROOT / ".streamlit" / "config.toml").read_text())
    assert cfg["browser"]["gatherUsageStats"] is False
    assert cfg["client"]["toolbarMode"] in ("viewer", "minimal")
    assert cfg["client"]["allowedOrigins"] == []  # no embedding page may send the app commands
    assert cfg["theme"]["base"] == "light" and cfg["theme"]["primaryColor"].startswith("#")


def test_every_option_is_one_streamlit_knows():
    from streamlit import config

    cfg = tomllib.loads((ROOT / ".streamlit" / "config.toml").read_text())
    known = set(config._config_options_template)
    for section, options in cfg.items():
        for name in options:
            assert f"{section}.{name}" in known, f"{section}.{name} is not a Streamlit {streamlit.__version__} option"


def test_readme_says_which_python_and_how_to_make_a_venv():
    readme = (ROOT / "README.md").read_text()
    assert "Python 3.11" in readme and "python3.11 -m venv .venv" in readme
    assert "pip install -r requirements.txt && streamlit run app.py" in readme
    assert "pip install -r requirements.txt && python -m pytest" in readme
