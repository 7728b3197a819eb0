"""Sim time from the samples themselves: the loop's nodes read no ``/clock``.

With ``use_sim_time`` rclpy's ``TimeSource`` subscribes to ``/clock``. In lockstep the plant
publishes ``/clock`` just before every sample, so each such reader costs every step a
delivery on the plant's path to its next sample (the plant writes to it before it writes
the sample) and a wake-up of the reader's process. Four readers (controller, mux,
disturbance node, recorder) cost the lockstep graph about a sixth of its steps per second;
taking ``/clock`` outside the executor (a polled reader) won none of it back, because the
delivery and the wake-up of the process's DDS receive thread remain (measured on the
``make bench`` machine).

The loop's nodes need no ``/clock``: every sample carries the plant's time, the stamp
the plant published ``/clock`` with just before it. :class:`SampleTimeSource` is rclpy's
``TimeSource`` without the ``/clock`` reader: :meth:`SampleTimeSource.advance`, which a
node calls with the stamp of each sample it accepts, moves the node's clock (with
``use_sim_time``; ``use_sim_time`` keeps its meaning and can be set live). The node's
clock then reads the plant time of its last sample, what it read with the ``/clock``
reader (the ``/clock`` of a sample arrives just before it). Only for nodes that time
everything by their samples: a ROS-time timer would not see the time move between samples.

rclpy offers no public way to give a node another time source: :func:`install` replaces
``Node._time_source`` (the one private attribute used; ``TimeSource`` subscribes through
its overridable ``_subscribe_to_clock_topic``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rclpy.clock import ROSClock
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg

from tsla_msgs_py.convert import ns_to_stamp

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["SampleTimeSource", "install"]

class SampleTimeSource(TimeSource):
    """rclpy's ``TimeSource`` driven by :meth:`advance` instead of a ``/clock`` reader."""

    _last_ns = -1

    def _subscribe_to_clock_topic(self) -> None:
        """No reader: the samples' stamps are the time."""

    def advance(self, stamp_ns: int) -> None:
        """Set the attached clocks to ``stamp_ns`` [ns of plant time] (with
        ``use_sim_time``; otherwise they read the system time and this does nothing)."""
        if not self.ros_time_is_active or stamp_ns == self._last_ns:
            return
        self._last_ns = stamp_ns
        self.clock_callback(ClockMsg(clock=ns_to_stamp(stamp_ns)))


def install(node: Node) -> SampleTimeSource:
    """Give ``node`` a :class:`SampleTimeSource` in place of rclpy's own (after its
    ``__init__``): the old one's ``/clock`` subscription and parameter callback go."""
    old: TimeSource = node._time_source
    old.detach_node()
    node.remove_on_set_parameters_callback(old._on_parameter_event)
    new = SampleTimeSource(node=node)
    clock = node.get_clock()
    assert isinstance(clock, ROSClock)  # what rclpy's Node.__init__ makes it
    new.attach_clock(clock)
    node._time_source = new
    return new
