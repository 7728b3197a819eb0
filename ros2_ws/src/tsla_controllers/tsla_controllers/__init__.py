"""TS-LA controllers: LQR, PI/PID and ANFIS laws (plain numerics) and their ROS nodes.

The laws (:mod:`.base`, :mod:`.lqr`, :mod:`.pid`, :mod:`.anfis`) import no ROS; the
nodes (:mod:`.nodes`, :mod:`.mux_node`) are thin adapters around them.
"""
