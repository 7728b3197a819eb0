# The plant of `tsla roa` and of the teacher study's regions, for every node of a graph:
# the IP02 DC motor behind a +-5 V amplifier (back-EMF-compensated force-to-voltage
# conversion), the 0.5 m track limit and its end stops 5 cm beyond it, at 200 Hz. A node
# takes the names it declares: the plant and the NMPC all of them; the LQR none (it commands
# a force, which the plant's actuator converts).
#   tsla up --mode lockstep --controllers nmpc --controller nmpc --set mux:fallback=nmpc \
#     --params examples/params/dc_motor_5v.yaml --initial-state 0 0 3.6652 0 --duration 6 \
#     --record nmpc_30deg
/**:
  ros__parameters:
    rate_hz: 200.0
    actuator.kind: dc_motor
    actuator.v_max: 5.0
    actuator.back_emf_compensation: true
    track_limit: 0.5
    track_end: 0.55
