"""Start, watch and stop a whole graph of nodes (the project's own ros2 launch).

:mod:`.graph` runs the processes (:class:`~.graph.GraphSpec`, :class:`~.graph.Graph`);
:mod:`.catalog` names the nodes it can start, their parameter specs and the ``-p`` text
of a value; :mod:`.overrides` parses and checks ``tsla up --set``; :mod:`.supervisor`
restarts a crashed node; :mod:`.status` is the live status line.
"""
