"""The test processes' ROS domains (:func:`process_domain`); the rule is in ``conftest.py``.

A module of its own, so that a test imports it by a name no other file shares (every test
folder's ``conftest`` is a module named ``conftest``).
"""

from __future__ import annotations

from collections.abc import Mapping

import pytest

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
