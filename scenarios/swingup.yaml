# Beyond the paper: a swing-up from hanging on the ip02 hardware profile, by the example
# controller plugin examples/tsla_swingup (energy pumping, then an LQR catch), beside LQR.
# Run: tsla experiment scenarios/swingup.yaml --out results_swingup
# (make setup builds examples/ so that the swingup controller is registered; check with
# python -c "from tsla_controllers import registry; print(registry.names())")
# No ANFIS is trained here, so the scenario has no stage1 or training (they are needed only
# when the controllers list anfis).
name: swingup
description: >-
  The cart-pole on the IP02 hardware profile (encoders, filtered velocities, DC motor at
  +-10 V behind a 12-bit DAC, one tick of command delay, dry friction) starts hanging at
  rest and is left undisturbed. The swingup plugin pumps energy into the pole with the cart
  kept near the centre and catches it upright with an LQR; LQR alone, designed to balance
  upright, cannot lift it. The track limit (+-0.4 m, about the IP02's travel) is the
  plant's safety stop. Reported: time to upright (|phi| < 15 deg from then on to the end of
  the run), peak |x|, and an animation of the swing-up.

plant:
  hardware: ip02                       # the profile's actuator and sensors (tsla_plant.hardware)
  rate_hz: 200.0                       # control rate [Hz]
  substeps: 5                          # RK4 steps per tick (1 ms)
  track_limit: 0.4                     # |x| beyond this trips the plant [m]
  initial_state: [0.0, 0.0, 0.0, 0.0]  # hanging at rest (theta = 0; upright is pi)

controllers: [swingup, lqr]   # tsla_controllers.registry names (swingup: a plugin)

tests:
  response:
    # The loop from the initial state with no disturbance, long enough to swing up (the
    # plugin gets upright in about 5 s) and to show it holds.
    duration: 12.0
    upright_band_deg: 15.0    # time_to_upright_s: |phi| stays below this to the end

metrics:
  settling_fraction: 0.02
  window: null

robustness:
  enabled: false              # the study knocks a balanced pole: not a swing-up question

animations:
  controller: swingup
  before: 0.0
  seconds: 8.0                # the swing-up and the catch
  fps: 10
  width: 480
  height: 300
