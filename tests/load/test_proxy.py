"""docs/serving.md's "A bigger class", on loopback: two app processes behind nginx with docs/hosting/nginx-mac-lab.conf.

Skips without nginx (`apt-get install nginx-light`); CI does not install it. A browser session opens the app
through the proxy, trains and pauses (the websocket passes the proxy), and a second session does the same.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
import urllib.request

import pytest
from harness import ROOT, free_port, in_thread, launch, serve

pytestmark = [pytest.mark.browser, pytest.mark.load]
SITE = ROOT / "docs" / "hosting" / "nginx-mac-lab.conf"


def nginx_conf(site: str, listen: int, backends: list[int], prefix) -> str:
    """A whole nginx.conf around the documented site config, with its ports replaced."""
    servers = "".join(f"    server 127.0.0.1:{p};\n" for p in backends)
    site = re.sub(r"(    server 127\.0\.0\.1:\d+;\n)+", servers, site, count=1)
    site = re.sub(r"listen 80;", f"listen 127.0.0.1:{listen};", site)
    return f"""daemon off;
pid {prefix}/nginx.pid;
error_log {prefix}/error.log;
events {{ worker_connections 256; }}
http {{
    access_log {prefix}/access.log;
    client_body_temp_path {prefix}/body;
    proxy_temp_path {prefix}/proxy;
{site}
}}
"""


def _two_sessions(url: str) -> None:
    """Two browser sessions through the proxy, each training and pausing."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch(pw)
        try:
            for _ in range(2):
                page = browser.new_context().new_page()
                page.set_default_timeout(60_000)
                page.goto(f"{url}/train?map=paper-6x6&budget=200000000&seeds=1")
                page.locator(".st-key-train_start button").first.click()
                label = page.locator(".st-key-progress .mac-lab-progress")
                label.filter(has_text="running").wait_for()
                page.locator(".st-key-train_pause button").first.click()
                label.filter(has_text="paused").wait_for()
                assert page.locator('[data-testid="stException"]').count() == 0
                page.context.close()
        finally:
            browser.close()


def test_two_app_processes_behind_nginx(tmp_path):
    nginx = shutil.which("nginx", path=f"{os.environ.get('PATH', '')}:/usr/sbin")
    if nginx is None:
        pytest.skip("nginx is not installed (apt-get install nginx-light)")
    if shutil.which("chromium") is None:
        pytest.skip("chromium is not on PATH")
    with serve(log_name="proxy-a-streamlit.log") as (url_a, _), serve(log_name="proxy-b-streamlit.log") as (url_b, _):
        backends = [int(u.rsplit(":", 1)[1]) for u in (url_a, url_b)]
        listen = free_port()
        conf = tmp_path / "nginx.conf"
        conf.write_text(nginx_conf(SITE.read_text(), listen, backends, tmp_path))
        subprocess.run([nginx, "-t", "-p", str(tmp_path), "-c", str(conf)], check=True, capture_output=True)
        proxy = subprocess.Popen([nginx, "-p", str(tmp_path), "-c", str(conf)], stderr=subprocess.PIPE)
        url = f"http://127.0.0.1:{listen}"
        try:
            deadline = time.monotonic() + 20
            while True:
                try:
                    with urllib.request.urlopen(url + "/_stcore/health", timeout=2) as r:
                        assert r.status == 200
                        break
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
            in_thread(lambda: _two_sessions(url))
        finally:
            proxy.terminate()
            proxy.wait(timeout=10)
        log = (tmp_path / "access.log").read_text()
        assert " 101 " in log, "no websocket upgrade went through the proxy"
