"""tests/load runs under CI (CI=true) or when asked (LOAD_SESSIONS=K or LOAD_TESTS=1); otherwise it skips, so
that a full local `python -m pytest` on a machine shared with other work does not load it with K browsers."""

import os
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))  # `from harness import ...`


def pytest_collection_modifyitems(items):
    here = pathlib.Path(__file__).parent
    wanted = (
        os.environ.get("CI", "").lower() == "true" or os.environ.get("LOAD_SESSIONS") or os.environ.get("LOAD_TESTS")
    )
    for item in items:
        if pathlib.Path(str(item.fspath)).is_relative_to(here) and not wanted:
            item.add_marker(
                pytest.mark.skip(reason="load tests run under CI=true, or with LOAD_SESSIONS=K / LOAD_TESTS=1")
            )
