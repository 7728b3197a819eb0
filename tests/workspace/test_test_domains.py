"""The test processes' ROS domains: distinct per xdist worker, pool domains included."""

from __future__ import annotations

import pytest
from domains import DOMAIN_BLOCK, process_domain

from tsla_tools.experiment.pool import worker_domains


def _block(environ: dict[str, str]) -> set[int]:
    """The domains a test process and its largest experiment pool (3 workers) use."""
    own = process_domain(environ, pid=12345)
    return {own, *worker_domains(3, {"ROS_DOMAIN_ID": str(own)})}


@pytest.mark.parametrize("base", [None, "20", "0"])
def test_xdist_workers_and_their_pools_never_share_a_domain(base: str | None) -> None:
    blocks = []
    for n in range(4):
        env = {"PYTEST_XDIST_WORKER": f"gw{n}"}
        if base is not None:
            env["TSLA_TEST_DOMAIN"] = base
        blocks.append(_block(env))
    assert all(len(b) == DOMAIN_BLOCK for b in blocks)
    assert len(set().union(*blocks)) == 4 * DOMAIN_BLOCK
    if base is not None:  # TSLA_TEST_DOMAIN is the first worker's own domain
        assert process_domain({"PYTEST_XDIST_WORKER": "gw0", "TSLA_TEST_DOMAIN": base},
                              0) == int(base)


def test_a_worker_is_the_same_domain_whatever_its_pid() -> None:
    env = {"PYTEST_XDIST_WORKER": "gw1"}
    assert process_domain(env, 1) == process_domain(env, 99999)


def test_without_xdist_the_hand_picked_domain_is_kept_else_10_to_89() -> None:
    assert process_domain({"TSLA_TEST_DOMAIN": "4"}, 777) == 4
    owns = {process_domain({}, pid) for pid in range(0, 400, 7)}
    assert len(owns) > 1  # the pid picks the block
    for own in owns:  # whole blocks: two runs' pools overlap only if their blocks are equal
        assert 10 <= own and own + DOMAIN_BLOCK - 1 <= 89 and (own - 10) % DOMAIN_BLOCK == 0


def test_a_worker_past_domain_101_is_refused_with_the_way_out() -> None:
    with pytest.raises(pytest.UsageError, match=r"TSLA_TEST_DOMAIN=96.*fewer workers"):
        process_domain({"PYTEST_XDIST_WORKER": "gw1", "TSLA_TEST_DOMAIN": "96"}, 0)
    with pytest.raises(pytest.UsageError, match=r"TSLA_TEST_DOMAIN='x'"):
        process_domain({"TSLA_TEST_DOMAIN": "x"}, 0)
