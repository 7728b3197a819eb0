"""The sweep's chunks on a Dask cluster (``--scheduler tcp://HOST:PORT``): the address
checked by its form before anything is made, then the chunks submitted and collected."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from tsla_tools.errors import SweepRunError
from tsla_tools.sweep.cases import ChunkTask, run_chunk


def check_scheduler(address: str) -> None:
    """Refuse a scheduler address Dask cannot connect to by its form (an unknown scheme such
    as ``http``, no host), before anything is written or a client is made: a client that
    fails on one never closes (60 s, then a traceback at exit)."""
    from distributed.comm.addressing import parse_address
    from distributed.comm.registry import backends

    try:
        scheme, location = parse_address(address, strict=True)
    except (ValueError, TypeError) as exc:
        raise SweepRunError(f"--scheduler {address!r}: {exc}; give the scheduler's address as "
                            "tcp://HOST:PORT (port 8786 by default)") from None
    if scheme not in backends:
        hint = (" (http is the dashboard's, port 8787; the scheduler listens on tcp, port 8786)"
                if scheme in ("http", "https") else "")
        raise SweepRunError(f"--scheduler {address!r}: unknown scheme {scheme!r}{hint}: give "
                            f"tcp://HOST:PORT (known schemes: {', '.join(sorted(backends))})")
    if not location or location.startswith(":"):
        raise SweepRunError(f"--scheduler {address!r} names no host: give tcp://HOST:PORT")


def run_dask(tasks: Sequence[ChunkTask], address: str, tag: str = "sweep",
             timeout: float = 30.0) -> Iterator[tuple[ChunkTask, dict[str, np.ndarray]]]:
    """Run chunks on the Dask cluster at ``address`` (``tcp://HOST:PORT``); ``tag`` prefixes
    the task keys; ``timeout`` bounds the connection [s]."""
    from distributed import Client, as_completed

    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise SweepRunError(f"cannot reach the Dask scheduler at {address}: {exc}; is the "
                            "cluster running (dask scheduler / dask worker)?") from exc
    try:
        futures = {client.submit(run_chunk, t, key=f"tsla-{tag}-{t.key}",
                                 pure=False): t for t in tasks}
        try:
            for fut in as_completed(list(futures), loop=client.loop):
                yield futures[fut], fut.result()
        finally:
            client.cancel(list(futures))
    finally:
        client.close()
