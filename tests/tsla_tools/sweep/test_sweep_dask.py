"""The Dask path: the same chunks on a LocalCluster give the same table.

The cluster runs on 127.0.0.1 with two worker processes started with the ROS wheels'
bootstrap variables (``worker_env``), and is shut down by the fixture.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tsla_tools.sweep import SweepRunError, read_table, run_sweep, worker_env

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, env=worker_env()) as cluster:
        yield cluster.scheduler_address


def test_dask_equals_in_process(scheduler: str, tmp_path: Path, small_spec: Any,
                                tables_equal: Any) -> None:
    spec = small_spec()
    local = run_sweep(spec, None, workers=1, progress=False)
    remote = run_sweep(spec, tmp_path / "d", scheduler=scheduler, progress=False,
                       figures=False)
    assert remote.summary.scheduler == f"dask {scheduler}"
    tables_equal(local.table, remote.table)
    tables_equal(local.table, read_table(tmp_path / "d" / "cases.parquet"))


def test_unreachable_scheduler_is_reported(small_spec: Any) -> None:
    with pytest.raises(SweepRunError, match="cannot reach the Dask scheduler"):
        run_sweep(small_spec(), None, scheduler="tcp://127.0.0.1:9", progress=False,
                  scheduler_timeout=2.0)


@pytest.mark.parametrize(("address", "says"), [
    ("http://127.0.0.1:8786", "unknown scheme 'http' (http is the dashboard's"),
    ("tcp://", "names no host"),
    ("127.0.0.1:8786", "give the scheduler's address as tcp://HOST:PORT"),
])
def test_a_scheduler_address_of_the_wrong_form_is_refused_at_once_from_the_cli(
        tmp_path: Path, address: str, says: str) -> None:
    """As typed: one line, exit 2, and no output folder made; no client is made, so none is
    left that never closes (before: 60 s, then a TimeoutError traceback at exit)."""
    import subprocess
    import sys

    tsla = Path(sys.executable).with_name("tsla")
    spec = Path(__file__).resolve().parents[3] / "scenarios" / "sweep_mass_length.yaml"
    proc = subprocess.run([str(tsla), "sweep", str(spec), "--out", str(tmp_path / "out"),
                           "--scheduler", address, "--yes"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "out").exists()
