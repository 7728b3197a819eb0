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
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from domains import DOMAIN_BLOCK, DOMAIN_LIMIT, XDIST_BASE, process_domain  # noqa: E402

__all__ = ["DOMAIN_BLOCK", "DOMAIN_LIMIT", "XDIST_BASE", "process_domain"]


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
