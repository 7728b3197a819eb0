"""rosbag2-compatible MCAP bags: write, read, inspect, export (no rosbag2 needed).

A bag is a directory holding ``<dir-name>_0.mcap`` (profile ``ros2``, schemas ``ros2msg``
with the full dependency text, messages ``cdr``) and ``metadata.yaml`` (rosbag2 version 9),
the layout ``ros2 bag record -s mcap`` writes on Jazzy, so ``ros2 bag info/play``, Foxglove
and the ``rosbags``/``mcap`` libraries open it.
"""

from __future__ import annotations

from tsla_tools.bag.reader import BagMessage, BagReader, TopicInfo
from tsla_tools.bag.writer import BagWriter

__all__ = ["BagMessage", "BagReader", "BagWriter", "TopicInfo"]
