import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
APP = str(ROOT / "app_script.py")


@pytest.fixture
def app_path():
    """Absolute path of app_script.py (AppTest resolves relative paths against the test file)."""
    return APP
