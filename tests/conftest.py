"""Shared fixtures. Every test process gets its own ROS_DOMAIN_ID and localhost-only DDS.

Domains (:func:`process_domain`): a test process owns a block of :data:`DOMAIN_BLOCK` ids, its
``ROS_DOMAIN_ID`` and the ones after it, which the experiment pool's workers take
(``tsla_tools.experiment.pool.worker_domains``: own+1 .. own+jobs, jobs <= 3). Under
pytest-xdist, worker ``gwN`` takes block N after the base, so the workers of one run never
share a domain; the base is ``TSLA_TEST_DOMAIN`` if set, else :data:`XDIST_BASE`. A run
without xdist takes ``TSLA_TEST_DOMAIN`` itself, or else a block picked by its pid in
10-89 (0-9 and 90-101 stay free for hand-picked domains).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

DOMAIN_BLOCK = 4
"""Domain ids per test process: its own and three for the experiment pool's workers."""
XDIST_BASE = 10
"""First domain of an xdist run without TSLA_TEST_DOMAIN (worker gwN: 10 + 4N)."""
DOMAIN_LIMIT = 102
"""Domain ids 0-101: the range ROS 2 recommends on Linux."""


def process_domain(environ: Mapping[str, str], pid: int) -> int:
    """This test process's ROS_DOMAIN_ID (see the module docstring).

    Raises
    ------
    pytest.UsageError
        If TSLA_TEST_DOMAIN is not an integer, or the worker's block would pass 101.
    """
    text = environ.get("TSLA_TEST_DOMAIN", "").strip()
    try:
        base = int(text) if text else None
    except ValueError:
        raise pytest.UsageError(f"TSLA_TEST_DOMAIN={text!r}: give a ROS domain id, e.g. "
                                "TSLA_TEST_DOMAIN=20") from None
    worker = environ.get("PYTEST_XDIST_WORKER", "")
    if not worker.startswith("gw"):
        return base if base is not None else 10 + (pid % 20) * DOMAIN_BLOCK
    n = int(worker[2:])
    own = (XDIST_BASE if base is None else base) + n * DOMAIN_BLOCK
    if own + DOMAIN_BLOCK > DOMAIN_LIMIT:
        raise pytest.UsageError(f"xdist worker {worker} on TSLA_TEST_DOMAIN={base}: its "
                                f"domains {own}-{own + DOMAIN_BLOCK - 1} pass "
                                f"{DOMAIN_LIMIT - 1}; give a lower TSLA_TEST_DOMAIN or "
                                "fewer workers (-n)")
    return own


# Isolate this test process's DDS traffic before anything imports rclpy.
if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(process_domain(os.environ, os.getpid()))
else:
    os.environ.setdefault("ROS_DOMAIN_ID", str(process_domain(os.environ, os.getpid())))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


@pytest.fixture(scope="session")
def rclpy_context() -> Iterator[None]:
    """rclpy initialised once for the whole test process."""
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def ros_node(rclpy_context: None) -> Iterator[object]:
    """A fresh rclpy node in the test process, destroyed afterwards."""
    import uuid

    import rclpy

    node = rclpy.create_node(f"test_{uuid.uuid4().hex[:8]}")
    yield node
    node.destroy_node()
