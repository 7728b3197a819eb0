"""The TS-LA graph's interface in one place: names, QoS, conversions, message definitions.

:mod:`tsla_msgs_py.topics` has no ROS import and can be used anywhere; :mod:`.qos` and
:mod:`.convert` import the ROS message and QoS types.
"""
