"""The signals every TS-LA node answers (ROS-free, so that the launcher can name them
without importing rclpy).

- SIGINT and SIGTERM stop it in order (:func:`tsla_msgs_py.runtime.run_nodes`);
- :data:`STACKS_SIGNAL` prints every thread's stack to its stderr, its log.
"""

from __future__ import annotations

import signal

STACKS_SIGNAL = signal.SIGUSR1
"""The signal on which a running node prints every thread's stack to stderr (its log):
the launcher sends it to a node that overran its stop budget, just before it kills it."""
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals on which a node stops in order."""
WATCHDOG_EXIT = 3
"""The exit code of a recorder whose own thread did not finish its stop in time, so that its
watchdog thread closed the bag (complete: summary, footer, metadata.yaml) and ended the
process: the bag is whole, the process's stop was not (its log holds every thread's
stack)."""
