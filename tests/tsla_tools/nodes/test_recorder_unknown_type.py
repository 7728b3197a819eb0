"""A topic whose type cannot be resolved is skipped with one warning; the bag stays complete.

Regression: ``msgdefs.UnknownTypeError`` no longer derives from ``BagError``, so the
recorder's ``except BagError`` let it escape the discovery timer and stop the recorder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from helpers import spin_until

from tsla_msgs_py import msgdefs, qos, topics
from tsla_msgs_py.errors import UnknownTypeError
from tsla_msgs_py.node import overrides
from tsla_tools.bag import BagReader

pytestmark = pytest.mark.ros
N = 40


def test_unknown_type_is_skipped_and_the_bag_stays_complete(rclpy_context: None,
                                                            tmp_path: Path, monkeypatch,
                                                            capfd) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from tsla_msgs_py.convert import state_to_joint_state
    from tsla_tools.nodes.recorder_node import Recorder

    real = msgdefs.message_class

    def lookup(type_name: str) -> Any:  # as if std_msgs were not installed
        if type_name == topics.TYPE_STRING:
            raise UnknownTypeError(f"cannot import the Python class of {type_name!r}")
        return real(type_name)

    monkeypatch.setattr(msgdefs, "message_class", lookup)
    out = tmp_path / "bag"
    rec = Recorder(parameter_overrides=overrides({
        "output": str(out), "topics": ["joint_states", "odd"], "discovery_period": 0.1}))
    import rclpy

    pub_node = rclpy.create_node("unknown_type_publisher")
    executor = SingleThreadedExecutor()
    executor.add_node(rec)
    executor.add_node(pub_node)

    try:
        # both publishers appear after the recorder started: discovery runs in its timer
        odd = pub_node.create_publisher(String, "odd", 10)
        js = pub_node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        assert spin_until(executor, lambda: js.get_subscription_count() >= 1
                          and "/odd" in rec._skipped, 20.0)
        for i in range(N):
            odd.publish(String(data=str(i)))
            js.publish(state_to_joint_state((float(i), 0.0, 3.0, 0.0), i + 1, 0.0))
        assert spin_until(executor, lambda: rec.received >= N, 20.0)  # no error out of it
        spin_until(executor, lambda: False, 0.5)  # more discovery rounds: still one warning
    finally:
        executor.shutdown()
        rec.close()
        rec.destroy_node()
        pub_node.destroy_node()
    log = capfd.readouterr().err
    assert len([ln for ln in log.splitlines() if "not recording /odd" in ln]) == 1, log
    reader = BagReader(out)
    msgs = list(reader.messages())
    assert not reader.truncated and (out / "metadata.yaml").is_file()
    assert sorted(reader.topics()) == ["/joint_states"]
    assert [m.msg.position[0] for m in msgs] == [float(i) for i in range(N)]
