"""Helpers of the view tests: the view node as a process, real headless Chromium, and the
pole's angle measured on a screenshot (an observer independent of the page's code).

Chromium is Debian's (``apt-get install -y chromium``, a ``make setup`` step); Playwright's
own browser download does not work here, so it is launched with ``executable_path``.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
import pytest
from helpers import ros_args, stop

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1280, "height": 800}
SCENE_CLIP = {"x": 0, "y": 160, "width": 860, "height": 640}
"""Screenshot region of the 3D scene: left of the control panel, below viser's notices."""
URL_RE = re.compile(r"serving (http://\S+?)/?[;\s]")


def need_chromium() -> None:
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium (make setup does)")


def start_view(log: Path, params: dict[str, Any] | None = None,
               timeout: float = 60.0) -> tuple[subprocess.Popen[str], str]:
    """Start the view node (``port:=0``) with its output in ``log``; return it and its URL."""
    values = {"port": 0, **(params or {})}
    cmd = [sys.executable, "-m", "tsla_tools.nodes.view_node", *ros_args(values)]
    with open(log, "w") as out:  # the child keeps its own descriptor
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, text=True,
                                env=os.environ.copy(), start_new_session=True)
    proc.captured = ""  # type: ignore[attr-defined]  # helpers.stop: no pipe to read
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        match = URL_RE.search(log.read_text())
        if match:
            return proc, match.group(1).rstrip("/") + "/"
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    stop(proc)
    raise AssertionError(f"the view did not start:\n{log.read_text()}")


@contextmanager
def browser() -> Iterator[tuple[Any, list[str]]]:
    """A headless Chromium page; also the list of requests to any host but 127.0.0.1."""
    from playwright.sync_api import sync_playwright

    need_chromium()
    outside: list[str] = []
    with tempfile.TemporaryDirectory(prefix="tsla-chromium-") as profile, \
            sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS,
            viewport=VIEWPORT)
        try:
            page = context.new_page()
            page.on("request", lambda r: outside.append(r.url) if urlparse(r.url).hostname
                    not in ("127.0.0.1", None) and not r.url.startswith("data:") else None)
            yield page, outside
        finally:
            context.close()


def view_state(page: Any) -> dict[str, str]:
    """The data attributes of ``#tsla-view`` (what the scene draws)."""
    return page.eval_on_selector(  # type: ignore[no-any-return]
        "#tsla-view", "e => Object.fromEntries(Object.entries(e.dataset))")


def wait_attr(page: Any, selector: str, js_test: str, timeout: float = 60.0,
              alive: Callable[[], None] | None = None) -> None:
    """Wait until ``js_test`` (an expression of ``e``, the element) holds; with ``alive``
    (e.g. ``graph.check_alive``), check every 2 s that the graph still runs, so that a
    node that died says why instead of the wait timing out."""
    from playwright.sync_api import TimeoutError as PageTimeout

    script = (f"() => {{ const e = document.querySelector({selector!r}); "
              f"return e !== null && ({js_test}); }}")
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            page.wait_for_function(script, timeout=max(1.0, min(left, 2.0)) * 1e3)
            return
        except PageTimeout:
            if alive is not None:
                alive()
            if time.monotonic() >= deadline:
                raise


def pole_angle(png: Path) -> float:
    """The drawn pole's deviation phi [rad] measured on a scene screenshot: the principal
    axis of the red pixels (the pole is the only red thing in the scene), with phi > 0
    when the top leans left (-x), valid for |phi| < 90 deg. The camera looks along +y at
    the plane of the pendulum, so angles in that plane are not distorted."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    ys, xs = np.nonzero((r > 100) & (g < 90) & (b < 90) & (r - g > 60))
    assert xs.size > 100, f"{png}: no pole drawn ({xs.size} red pixels)"
    pts = np.c_[xs, -ys].astype(float)
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    d = vt[0] if vt[0][1] >= 0 else -vt[0]
    return math.atan2(-d[0], d[1])


def field(page: Any, label: str) -> Any:
    """The input of the page's control labelled ``label`` (viser puts the label beside it)."""
    return page.locator(f"xpath=//label[normalize-space()={label!r}]/ancestor::div[2]"
                        "//input[not(@type='hidden')]")


def type_into(page: Any, label: str, text: str, echo: str) -> None:
    """Type ``text`` into a control and wait until the server has it (``#tsla-inputs``
    ``data-<echo>``), so that a click that follows uses it."""
    box = field(page, label)
    box.fill(text)
    wait_attr(page, "#tsla-inputs", f"e.dataset[{echo!r}] === {text!r}")


def choose(page: Any, label: str, option: str, echo: str) -> None:
    """Pick ``option`` of a dropdown control and wait until the server has it."""
    field(page, label).click()
    page.get_by_role("option", name=option, exact=True).click()
    wait_attr(page, "#tsla-inputs", f"e.dataset[{echo!r}] === {option!r}")


def click(page: Any, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


def press(page: Any, name: str, timeout: float = 60.0) -> dict[str, str]:
    """Click a button and wait for the page's answer (``#tsla-message``): its data
    attributes and its ``text``."""
    seq = int(page.eval_on_selector("#tsla-message", "e => e.dataset.seq"))
    click(page, name)
    wait_attr(page, "#tsla-message", f"Number(e.dataset.seq) > {seq}", timeout)
    out: dict[str, str] = page.eval_on_selector(
        "#tsla-message", "e => ({...e.dataset, text: e.innerText})")
    return out


def settle(page: Any, frames: int = 3) -> None:
    """Wait for ``frames`` animation frames of the page (the scene re-renders on them)."""
    page.evaluate("n => new Promise(done => { const step = k => k ? "
                  "requestAnimationFrame(() => step(k - 1)) : done(); step(n); })", frames)
