"""QoS profiles of the graph's topics.

State and command topics are RELIABLE. Their *writers* keep a deep KEEP_LAST history
(10000 samples: 50 s at 200 Hz, about 15 s of a lockstep run at full speed), so that an
observer that falls behind (a recorder, a test, a busy machine) catches up instead of
losing samples: a RELIABLE KEEP_LAST writer drops what leaves its history, acknowledged or
not. Observers that need every sample read with the same depth. (The memory is allocated
as samples queue up: a few MB at most.)
The nodes *in the loop* read with :data:`LOOP_QOS`, a shallow queue: they act on the
newest sample, and a flood of rejected messages on a topic is dropped by the middleware
instead of delaying the real samples behind it (in lockstep every sample still reaches
them: the plant does not advance before the loop has answered it). ``/clock`` matches
rclpy's time-source subscription (depth 1). ``controllers/active`` is latched
(TRANSIENT_LOCAL, depth 1): a controller that starts late still learns who is active.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
DISTURBANCE_QOS = COMMAND_QOS
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=3,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
"""What the plant, the controllers, the mux and the disturbance node subscribe with.

Depth 3 (measured with ``make bench``): a node that falls behind takes the newest samples
and drops the stale backlog. Against depth 10, a 20 s 1 kHz run went from 957 Hz, 3.6 %
deadline misses and a p50 latency of 3.7 ms (commands coming back a queue late) to
985 Hz, 1.4 % and 1.8 ms; depth 1 gave 981 Hz but let a 5 kHz flood displace real samples
(17 watchdog trips, against 5-6 at depth 3 and 10)."""
TICK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=128,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
"""What a realtime plant's tick thread reads its inputs with (``cmd_force``,
``disturbance``; :mod:`tsla_msgs_py.polled`): it takes everything queued once a tick, and
keeps the newest valid command, so its queue must hold a tick's worth of messages. At
:data:`LOOP_QOS`'s depth 3 a 5 kHz flood of garbage on ``cmd_force`` (25 messages per
200 Hz tick) pushed the real command out before the tick took it, and the pendulum fell
(``make bench``, flood section); 128 holds a 25 kHz flood at 200 Hz."""
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
OBSERVER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
"""What an observer that shows only the newest sample reads ``joint_states`` with (the
status line of ``tsla up`` and ``tsla status``): BEST_EFFORT, so that the plant's writer
keeps no reliability state for it (no acknowledgements, no resends), and depth 1, so
that what it does not take is overwritten in place."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)
RECORDER_DEPTH = 10000
"""The depth of the recorder's readers (its QoS otherwise adapts to the publishers'):
deep, so that a recorder that takes in batches, or lags a fast lockstep graph, drops
nothing."""
ACTIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)

SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""The nodes' own services (``~/reset``, ``~/impulse``): as deep as rclpy's parameter
services (``qos_profile_parameters``, depth 1000), so that a burst of requests is answered
in full instead of the default depth of 10 dropping all but the last few."""
