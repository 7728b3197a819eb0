"""The TS-LA graph's interface in one place: names, QoS, conversions, message definitions,
parameter specs and the node base.

No ROS import (usable anywhere, e.g. by the launcher and the README generator):
:mod:`.topics`, :mod:`.errors`, :mod:`.paramspec` (declarative node parameters),
:mod:`.paramdoc` (the README's parameter tables), :mod:`.msgdefs`, :mod:`.formats`
(the named outside formats: JSON, YAML, parameter values), :mod:`.types` (the numerics'
``FloatArray``, shared by every package). With ROS: :mod:`.qos`,
:mod:`.convert`, :mod:`.node` (``SpecNode``, the base of every node), :mod:`.runtime`
(``run_node``), :mod:`.params_client`.
"""
