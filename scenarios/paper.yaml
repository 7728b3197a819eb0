# The paper's experiments, as far as the paper states them; every open choice is made here
# and written down (errata.md: "What the paper leaves open"). Copy this file and edit it.
# Run: tsla experiment scenarios/paper.yaml --out results
# The whole file is checked before anything runs (tsla_tools.experiment.scenario_schema):
# unknown keys (with the nearest known one), types, ranges, and names that become folders
# (stage names: letters, digits, '_', '-', '.'); every problem is listed with its key path.
name: paper
description: >-
  Stage 1: LQR (Q = diag(1200, 0, 100, 0), R = 1) drives the loop under disturbances and
  is recorded. Stage 2: an ANFIS (4 inputs, 2 gbellmf each, 16 rules, 50 epochs, 500
  training / 91 checking points) is trained from those bags and drives the loop. Then PI,
  PID, LQR and TS-LA face the impulse test (Table 4 (impulse comparison), Figs. 13-15) and
  the white-noise test (Table 5, Figs. 16-18).

# Parameters of the plant node (flat ROS names); the controllers' design model is the same.
plant:
  rate_hz: 200.0          # control rate [Hz]
  substeps: 5             # RK4 steps per tick (1 ms)
  actuator.kind: ideal    # the paper's linear design applies the force directly
  initial_state: [0.0, 0.0, 3.141592653589793, 0.0]   # upright at rest (paper 4.2)

controllers: [pi, pid, lqr, anfis]   # tsla_controllers.registry names; anfis = the stage-2
                                     # ANFIS (the report's TS-LA)

stage1:
  # The training database: LQR under knocks and noise, with seeds the tests do not use.
  - name: lqr_knocks_noise
    duration: 30.0
    impulse: {target: pole, magnitude: 0.03, width: 0.1, times: [2.0, 9.0, 16.0, 23.0]}
    noise: {enabled: true, target: pole, power: 1.0e-4, ts: 0.01, seed: 1, start: 0.0}

training:
  epochs: 50
  mfs: 2
  mf: gbellmf
  train: 500
  check: 91
  seed: 0
  error_tolerance_percent: 0.0   # Table 2: error goal 0

tests:
  impulse:
    # "a sharp knock given to the pendulum" at t = 20 s, "constructed using two step inputs
    # cascading with each other", repeated with magnitude constants 10, 20, 30; Table 4
    # (impulse comparison) reports the mean. Choice: a torque on the pole hinge of
    # magnitude x 1 mN m, held for 0.1 s between the two steps (impulse 1-3 mN m s).
    target: pole
    time: 20.0
    width: 0.1
    magnitudes: [10, 20, 30]
    unit: 0.001             # N m per magnitude constant
    duration: 35.0          # 15 s after the knock
  noise:
    # Continuous band-limited white noise from t = 0 ("crosswind and shear force"):
    # Simulink semantics, variance = power / Ts. Choice: a torque on the pole hinge.
    target: pole
    power: 1.0e-4           # [N^2 m^2 s]
    ts: 0.01                # [s]
    seed: 23341             # Simulink's default seed
    duration: 30.0

metrics:
  settling_fraction: 0.02   # band = 2 % of the peak |phi| after the onset (lsiminfo-like)
  window: null              # from the onset to the end of the run

robustness:
  # Beyond the paper: every controller, designed/trained on the nominal plant, against a
  # perturbed plant (mass and length x0.5/x1.5 with a rod's inertia, friction x5, the
  # dc_motor actuator saturating at 10 V and 5 V, a control delay of 1 and 2 ticks) and a
  # perturbed loop (IP02 encoder quantisation, plus position noise, plus filtered
  # velocities at 50/20/10 Hz, plus a tick of delay; and the whole ip02 profile).
  # A harder knock than the tests', so that the margins show: 0.3 N m for 0.1 s at 1 s.
  enabled: true
  duration: 10.0
  impulse: {target: pole, magnitude: 0.3, width: 0.1, time: 1.0}
  graph_check: 4            # re-run this many cases on the ROS graph (lockstep) and compare:
                            # nominal, then the model, actuator and loop (delay, sensors,
                            # ip02) cases that change the outcome most

hardware_tests:
  # Beyond the paper: the tests above, every controller, again on the ip02
  # hardware profile (tsla_plant.hardware: IP02 encoders, velocities from a 50 Hz filtered
  # differentiator, DC motor at +-10 V behind a 12-bit DAC, one tick of command delay, dry
  # friction of the cart). The profile's settings replace this file's plant settings where
  # it has its own (actuator.kind). The report puts its tables beside the ideal ones and
  # its metrics use the true state (true_state). runner: offline = the offline core
  # (tsla_plant.integrate), which equals the lockstep graph sample for sample (16 runs in
  # seconds instead of ~10 minutes of graph); graph_check re-runs these on the graph and
  # compares them (runner: graph would run all 16 on the graph).
  profiles: [ip02]
  runner: offline
  graph_check: [noise/lqr]

sweep:
  # Beyond the paper: the stability region over pole mass x pole length (41 x 41,
  # x0.25 to x2, uniform rod), with TS-LA added to the file's controllers (offline, batched).
  spec: sweep_mass_length.yaml

animations:
  # Beyond the paper: one GIF per test, of the TS-LA run, 4 s from 0.5 s before
  # the disturbance onset, 15 frames per second, 480 x 300 px (and one of each hardware
  # profile graph check).
  controller: anfis
  before: 0.5
  seconds: 4.0
  fps: 15
  width: 480
  height: 300
