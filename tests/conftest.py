"""Shared fixtures. Every test process gets its own ROS_DOMAIN_ID and localhost-only DDS."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

# Isolate this test process's DDS traffic before anything imports rclpy.
os.environ.setdefault("ROS_DOMAIN_ID", str(int(os.environ.get("TSLA_TEST_DOMAIN", 0)) or
                                           (os.getpid() % 80) + 10))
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
