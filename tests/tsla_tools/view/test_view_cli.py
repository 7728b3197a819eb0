"""``tsla view``: serves on 127.0.0.1 by default and says so; refuses an address it cannot
serve on with exit code 2; stops on Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
from viewkit import URL_RE

pytestmark = [pytest.mark.ros]
TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"


def test_serves_on_localhost_and_says_so(tmp_path: Path) -> None:
    log = tmp_path / "view.log"
    with open(log, "w") as out:
        proc = subprocess.Popen([str(TSLA), "view", "--port", "0"], stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not URL_RE.search(log.read_text()) and time.monotonic() < deadline:
            assert proc.poll() is None, log.read_text()
            time.sleep(0.1)
        text = log.read_text()
        match = URL_RE.search(text)
        assert match, text
        assert match.group(1).startswith("http://127.0.0.1:")
        assert "bound to 127.0.0.1: this machine only" in text
        with urllib.request.urlopen(match.group(1), timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read(2000).lower()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 0


@pytest.mark.parametrize("bind", ["192.0.2.1", "no-such-host.invalid"])
def test_refuses_an_address_it_cannot_serve_on(bind: str) -> None:
    proc = subprocess.run([str(TSLA), "view", "--bind", bind], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert f"bind={bind!r}" in proc.stderr and "127.0.0.1" in proc.stderr
