"""The experiment's run pool: the workers' ROS domains (the runs themselves: test_experiment)."""

from __future__ import annotations

import pytest

from tsla_tools.errors import ToolError
from tsla_tools.experiment.pool import DOMAINS_ENV, RunPool, default_jobs, worker_domains


def test_default_jobs_is_one_more_than_the_cores_up_to_three() -> None:
    assert [default_jobs(n) for n in (1, 2, 3, 16)] == [2, 3, 3, 3]
    assert default_jobs(0) == 2  # os.cpu_count() may say None (0 here): as one core


def test_worker_domains_follow_ours_and_never_take_it() -> None:
    assert worker_domains(2, {"ROS_DOMAIN_ID": "21"}) == [22, 23]
    assert worker_domains(3, {}) == [1, 2, 3]  # ROS_DOMAIN_ID unset is domain 0
    assert worker_domains(2, {"ROS_DOMAIN_ID": "101"}) == [0, 1]  # wraps within 0-101


def test_worker_domains_from_the_environment() -> None:
    assert worker_domains(2, {DOMAINS_ENV: "30, 31,32", "ROS_DOMAIN_ID": "30"}) == [30, 31]


@pytest.mark.parametrize(("text", "needle"), [
    ("30;31", "comma-separated"), ("30", "give 2 different"), ("30,30", "give 2 different"),
    ("30,102", "0-101")])
def test_bad_worker_domains_are_refused_with_the_value(text: str, needle: str) -> None:
    with pytest.raises(ToolError, match=needle) as err:
        worker_domains(2, {DOMAINS_ENV: text})
    assert f"{DOMAINS_ENV}={text!r}" in str(err.value)  # names the value it refuses


def test_a_pool_of_one_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="jobs=1"):
        RunPool(tmp_path, {}, compose=True, jobs=1)
