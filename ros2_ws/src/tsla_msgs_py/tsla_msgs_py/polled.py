"""Subscriptions that no executor wakes for: a thread of the node takes from them itself.

A realtime plant ticks in its own thread and needs the commands only at its next tick.
Taken through the executor, every command and every disturbance woke the executor
thread of the plant's process (1,000 of each a second at 1 kHz), and each of those
callbacks held the GIL just when the tick thread woke for its deadline. A
:class:`PolledSubscription` is an rcl subscription of the node (``ros2 topic info``
shows the node as its subscriber) that is not registered with it: no executor waits on
it, and :meth:`PolledSubscription.take` empties its queue from the calling thread.

rclpy offers no public way to subscribe outside the executor: its ``EventsExecutor``
(:mod:`tsla_msgs_py.runtime`'s default) runs every subscription of a node whatever its
callback group says, so the subscription is made the way ``Node.create_subscription``
makes it, without the registration.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, TypeAlias, TypeVar

if TYPE_CHECKING:  # the default (Python 3.13's TypeVar(default=)) is the checker's only
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from typing_extensions import TypeVar as DefaultedTypeVar

    MsgT = DefaultedTypeVar("MsgT", default=bytes)
else:
    MsgT = TypeVar("MsgT")

__all__ = ["PolledSubscription", "Sink", "received_at"]

Sink: TypeAlias = Callable[[MsgT, Mapping[str, int | None]], None]
"""``(message, rclpy message info)``: the message is its CDR bytes (``raw``; ``Sink`` is
``Sink[bytes]``) or a message object (a ``Sink[object]`` narrows it or reads it with
:mod:`tsla_msgs_py.inputs`); ``info["received_timestamp"]`` is the DDS reception
time [ns, system clock], ``info["source_timestamp"]`` the writer's."""


class PolledSubscription:
    """An rcl subscription of ``node`` on ``topic`` that the owner's thread polls.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that subscribes (its name is the subscriber's in the graph).
    msg_type : type
        The ROS message class.
    topic : str
        Relative or absolute, resolved as ``create_subscription`` resolves it.
    qos_profile : rclpy.qos.QoSProfile
        As for ``create_subscription``.
    raw : bool
        Take the CDR bytes instead of message objects (as ``create_subscription(...,
        raw=True)``; :mod:`tsla_msgs_py.cdr` reads them).
    """

    def __init__(self, node: Node, msg_type: type, topic: str, qos_profile: QoSProfile,
                 raw: bool = False) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type

        # a bad name fails here, as in create_subscription
        self.topic_name: str = node.resolve_topic_name(topic)
        check_is_valid_msg_type(msg_type)  # also loads the type support, as it does there
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos_profile.get_c_qos_profile())
        self.msg_type = msg_type
        self.qos_profile = qos_profile
        self.raw = bool(raw)

    def take(self, sink: Sink[MsgT], limit: int | None = None) -> int:
        """Take what is queued (at most ``limit``, by default the QoS depth: all of it)
        into ``sink``; return how many."""
        limit = max(1, int(self.qos_profile.depth)) if limit is None else limit
        n = 0
        with self.handle:
            while n < limit:
                got = self.handle.take_message(self.msg_type, self.raw)
                if got is None:
                    break
                sink(got[0], got[1])
                n += 1
        return n

    def destroy(self) -> None:
        """Destroy the subscription (before its node)."""
        self.handle.destroy_when_not_in_use()


def received_at(info: Mapping[str, int | None], now: float, wall_ns: int) -> float:
    """The DDS reception time of a message on a monotonic clock that reads ``now`` [s]
    when the system clock reads ``wall_ns`` [ns]; ``now`` if the info has none.

    Never later than ``now``: the reception came before the take.
    """
    received = info.get("received_timestamp")
    if not received:
        return now
    return now - max(0, wall_ns - int(received)) * 1e-9
