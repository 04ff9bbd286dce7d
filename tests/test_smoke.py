import subprocess
import sys


def test_mac_core_imports_without_streamlit():
    code = (
        "import sys; sys.modules['streamlit'] = None\n"
        "import mac_core\n"
        "assert 'streamlit' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "print(mac_core.PRESETS['paper-6x6'].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(6, 6)"


def test_home_page_renders(app_path):
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(app_path, default_timeout=30).run()
    assert not at.exception
    assert any("MAC Lab" in t.value for t in at.title)
