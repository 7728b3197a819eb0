"""The observers :mod:`bench_asused` attaches to a running ``tsla up``, each a process.

``reader TOPIC`` is what a user's ``ros2 topic echo`` or node is: an rclpy process taking
every message on ``joint_states`` or ``/clock`` with the default QoS (RELIABLE, KEEP_LAST
10) on a SingleThreadedExecutor. ``browser URL`` is the view page open in Debian's
headless Chromium, driven by Playwright as the view tests open it. Each prints ``ready``
once it has what it observes, and one JSON line when stopped with SIGINT.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from typing import Any

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]
"""As tests/tsla_tools/view/viewkit.py launches it (Playwright's own download fails here)."""


def reader(topic: str) -> int:
    """An extra observer: takes every message on ``topic`` (default QoS), prints ``ready``
    at the first and ``{"taken": N}`` when stopped."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from tsla_msgs_py import topics

    kinds = {topics.CLOCK: Clock, topics.JOINT_STATES: JointState}
    if topic not in kinds:
        print(f"reader: topic {topic!r}: use {topics.JOINT_STATES} or {topics.CLOCK}",
              file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node(f"bench_reader_{os.getpid()}")
    taken = [0]

    def on_msg(_msg: Any) -> None:
        if not taken[0]:
            print("ready", flush=True)
        taken[0] += 1

    node.create_subscription(kinds[topic], topic, on_msg, 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(json.dumps({"taken": taken[0], "cpu_s": round(time.process_time(), 3)}),
              flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def browser(url: str, timeout_s: float = 240.0) -> int:
    """The view page open in headless Chromium until SIGINT: prints ``ready`` once the page
    draws a sample, and at the end ``{"ready_after_s": T, "ws_frames": N}``: the WebSocket
    frames the page received from the view after ``ready`` (the browser's network events,
    which come even while the page's script is busy drawing). It asks the page nothing
    after ``ready``: on a loaded machine a page busy drawing answers in seconds to
    minutes. Before ``ready``,
    SIGINT stops it at once (a loaded machine takes minutes to start Chromium);
    ``timeout_s`` bounds each step of the start."""
    from playwright.sync_api import sync_playwright

    if not os.access(CHROMIUM, os.X_OK):
        print(f"{CHROMIUM} is missing: apt-get install -y chromium", file=sys.stderr)
        return 2
    stop: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        stop.append(signum)
        if not ready:
            raise KeyboardInterrupt

    ready = False
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    got: dict[str, Any] = {}
    t0 = time.monotonic()
    ms = timeout_s * 1e3
    try:
        with tempfile.TemporaryDirectory(prefix="tsla-chromium-") as profile, \
                sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS,
                viewport={"width": 1280, "height": 800}, timeout=ms)
            try:
                print(f"chromium up after {time.monotonic() - t0:.1f} s", flush=True)
                page = context.new_page()
                frames = [0]  # counted from ready on: the view's updates reaching the page
                page.on("websocket", lambda ws: ws.on(
                    "framereceived", lambda _f: frames.__setitem__(0, frames[0] + 1)))
                page.goto(url, timeout=ms)
                print(f"page loaded after {time.monotonic() - t0:.1f} s", flush=True)
                page.wait_for_function(
                    "() => { const e = document.querySelector('#tsla-view'); "
                    "return e !== null && e.dataset.stampNs !== undefined; }", timeout=ms)
                ready = True
                frames[0] = 0
                got["ready_after_s"] = round(time.monotonic() - t0, 1)
                print(f"drawing after {got['ready_after_s']} s", flush=True)
                print("ready", flush=True)
                while not stop:
                    page.wait_for_timeout(500)
                got["ws_frames"] = frames[0]
            finally:
                print("closing Chromium", flush=True)
                context.close()
    except KeyboardInterrupt:
        print(f"stopped before the page drew ({time.monotonic() - t0:.1f} s)", flush=True)
        return 1
    print(json.dumps(got), flush=True)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="role", required=True)
    sub.add_parser("reader").add_argument("topic")
    sub.add_parser("browser").add_argument("url")
    args = parser.parse_args()
    return reader(args.topic) if args.role == "reader" else browser(args.url)


if __name__ == "__main__":
    raise SystemExit(main())
