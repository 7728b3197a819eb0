# Beyond the paper: a constrained MPC as the stage-1 teacher, an ANFIS trained on its
# decisions as the fast stand-in, compared with LQR under the Quanser IP02 actuator. Any
# registered controller (a plugin too) can teach: name it in teachers[i].controller, with
# its own parameters in teachers[i].params.
# Run: tsla teacher scenarios/mpc_teacher.yaml --out results/teacher   (make teacher)
name: mpc_teacher
description: >-
  Stage 1: the MPC (horizon 100 ticks = 0.5 s at 200 Hz; amplifier +-v_max through the
  back-EMF-compensated force-to-voltage conversion; track |x| <= 0.45 m) drives a lockstep
  graph from a designed set of initial conditions and knocks that reach into the
  saturating region (up to ~98 % of its own region of attraction), recorded into bags.
  Stage 2: an ANFIS (4 inputs, 2 gbellmf each, 16 rules) is trained on those bags
  (tsla train ... --teacher mpc). Then LQR, MPC and the ANFIS are compared at +-5 V and
  +-10 V.

# The plant (flat names). The MPC node gets the same model.*, actuator.*, rate_hz and
# track_limit; actuator.v_max is set per teacher below.
plant:
  rate_hz: 200.0
  substeps: 5
  actuator.kind: dc_motor
  actuator.back_emf_compensation: true
  track_limit: 0.5            # the amplifier trips off beyond |x| = 0.5 m

# The MPC node's own parameters (tsla_controllers.mpc_spec.MPC_SPEC), wherever it runs
# (teacher or compared controller).
mpc:
  horizon: 100                # 0.5 s; 200 ticks gives the same regions (measured)
  track_margin: 0.05          # the QP keeps |x| <= 0.45 m
  Q: [1200.0, 0.0, 100.0, 0.0]
  R: 1.0
  max_iter: 1000              # measured: recovered trials need <= ~400 OSQP iterations; more
                              # only delays the fallback on states that are lost anyway

# Episode design (deviation from upright [x, xdot, phi, phidot]): from rest along +-phi at
# four amplitudes up to ~98 % of the MPC's region (5 V: 0.332 rad; 10 V: 0.473 rad), along
# +-x at three up to 0.42 m (its region is its QP bound, 0.45 m), hinge knocks of both signs
# at four sizes up to ~97 % of its largest knock (5 V: 0.46 N m; 10 V: 0.68 N m), so that
# the student sees the boundary it is to reproduce (at 90 % it stayed short of it: measured),
# four mixed starts (seeded uniform draws in
# [+-0.3 m, +-0.5 m/s, +-0.2 rad, +-1 rad/s], phi scaled with the region), and two runs
# from rest under band-limited hinge noise (the strongest seeds/powers that never trip:
# checked offline). No episode may fall: a fall's pairs would teach the ANFIS the swing
# (the study warns if one trips). Held out from training: one mixed start and one phi
# amplitude not in the training set.
teachers:
  - name: v5
    v_max: 5.0
    controller: mpc             # any registered controller (default mpc)
    heldout: [mixed_heldout, phi_heldout]
    episodes:
      - {name: phi_p1, duration: 3.0, initial: [0.0, 0.0, 0.10, 0.0]}
      - {name: phi_n1, duration: 3.0, initial: [0.0, 0.0, -0.10, 0.0]}
      - {name: phi_p2, duration: 3.0, initial: [0.0, 0.0, 0.20, 0.0]}
      - {name: phi_n2, duration: 3.0, initial: [0.0, 0.0, -0.20, 0.0]}
      - {name: phi_p3, duration: 3.0, initial: [0.0, 0.0, 0.30, 0.0]}
      - {name: phi_n3, duration: 3.0, initial: [0.0, 0.0, -0.30, 0.0]}
      - {name: phi_p4, duration: 3.0, initial: [0.0, 0.0, 0.325, 0.0]}
      - {name: phi_n4, duration: 3.0, initial: [0.0, 0.0, -0.325, 0.0]}
      - {name: x_p1, duration: 3.0, initial: [0.15, 0.0, 0.0, 0.0]}
      - {name: x_n1, duration: 3.0, initial: [-0.15, 0.0, 0.0, 0.0]}
      - {name: x_p2, duration: 3.0, initial: [0.30, 0.0, 0.0, 0.0]}
      - {name: x_n2, duration: 3.0, initial: [-0.30, 0.0, 0.0, 0.0]}
      - {name: x_p3, duration: 3.0, initial: [0.42, 0.0, 0.0, 0.0]}
      - {name: x_n3, duration: 3.0, initial: [-0.42, 0.0, 0.0, 0.0]}
      - {name: knock_p1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.13, width: 0.1, times: [0.3]}}
      - {name: knock_n1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.13, width: 0.1, times: [0.3]}}
      - {name: knock_p2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.26, width: 0.1, times: [0.3]}}
      - {name: knock_n2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.26, width: 0.1, times: [0.3]}}
      - {name: knock_p3, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.39, width: 0.1, times: [0.3]}}
      - {name: knock_n3, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.39, width: 0.1, times: [0.3]}}
      - {name: knock_p4, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.45, width: 0.1, times: [0.3]}}
      - {name: knock_n4, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.45, width: 0.1, times: [0.3]}}
      - {name: mixed1, duration: 3.0, initial: [0.183, 0.308, 0.006, -0.428]}
      - {name: mixed2, duration: 3.0, initial: [-0.268, -0.117, -0.037, -0.909]}
      - {name: mixed3, duration: 3.0, initial: [-0.271, 0.499, 0.061, -0.531]}
      - {name: mixed4, duration: 3.0, initial: [-0.039, 0.474, 0.159, 0.688]}
      - {name: noise1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         noise: {enabled: true, target: pole, power: 0.001, ts: 0.01, seed: 12}}
      - {name: noise2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         noise: {enabled: true, target: pole, power: 0.001, ts: 0.01, seed: 22}}
      - {name: mixed_heldout, duration: 3.0, initial: [0.2, -0.3, -0.15, 0.6]}
      - {name: phi_heldout, duration: 3.0, initial: [0.0, 0.0, 0.26, 0.0]}
  - name: v10
    v_max: 10.0
    controller: mpc
    heldout: [mixed_heldout, phi_heldout]
    episodes:
      - {name: phi_p1, duration: 3.0, initial: [0.0, 0.0, 0.14, 0.0]}
      - {name: phi_n1, duration: 3.0, initial: [0.0, 0.0, -0.14, 0.0]}
      - {name: phi_p2, duration: 3.0, initial: [0.0, 0.0, 0.28, 0.0]}
      - {name: phi_n2, duration: 3.0, initial: [0.0, 0.0, -0.28, 0.0]}
      - {name: phi_p3, duration: 3.0, initial: [0.0, 0.0, 0.42, 0.0]}
      - {name: phi_n3, duration: 3.0, initial: [0.0, 0.0, -0.42, 0.0]}
      - {name: phi_p4, duration: 3.0, initial: [0.0, 0.0, 0.46, 0.0]}
      - {name: phi_n4, duration: 3.0, initial: [0.0, 0.0, -0.46, 0.0]}
      - {name: x_p1, duration: 3.0, initial: [0.15, 0.0, 0.0, 0.0]}
      - {name: x_n1, duration: 3.0, initial: [-0.15, 0.0, 0.0, 0.0]}
      - {name: x_p2, duration: 3.0, initial: [0.30, 0.0, 0.0, 0.0]}
      - {name: x_n2, duration: 3.0, initial: [-0.30, 0.0, 0.0, 0.0]}
      - {name: x_p3, duration: 3.0, initial: [0.42, 0.0, 0.0, 0.0]}
      - {name: x_n3, duration: 3.0, initial: [-0.42, 0.0, 0.0, 0.0]}
      - {name: knock_p1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.19, width: 0.1, times: [0.3]}}
      - {name: knock_n1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.19, width: 0.1, times: [0.3]}}
      - {name: knock_p2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.38, width: 0.1, times: [0.3]}}
      - {name: knock_n2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.38, width: 0.1, times: [0.3]}}
      - {name: knock_p3, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.57, width: 0.1, times: [0.3]}}
      - {name: knock_n3, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.57, width: 0.1, times: [0.3]}}
      - {name: knock_p4, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: 0.66, width: 0.1, times: [0.3]}}
      - {name: knock_n4, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         impulse: {target: pole, magnitude: -0.66, width: 0.1, times: [0.3]}}
      - {name: mixed1, duration: 3.0, initial: [-0.065, -0.007, 0.099, -0.878]}
      - {name: mixed2, duration: 3.0, initial: [0.033, -0.229, 0.213, -0.872]}
      - {name: mixed3, duration: 3.0, initial: [0.108, 0.37, -0.153, 0.791]}
      - {name: mixed4, duration: 3.0, initial: [0.223, -0.481, 0.116, -0.998]}
      - {name: noise1, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         noise: {enabled: true, target: pole, power: 0.002, ts: 0.01, seed: 21}}
      - {name: noise2, duration: 3.0, initial: [0.0, 0.0, 0.0, 0.0],
         noise: {enabled: true, target: pole, power: 0.002, ts: 0.01, seed: 22}}
      - {name: mixed_heldout, duration: 3.0, initial: [0.2, -0.3, -0.21, 0.6]}
      - {name: phi_heldout, duration: 3.0, initial: [0.0, 0.0, 0.36, 0.0]}

# Stage 2: MATLAB anfis semantics (tsla train). 3 MFs per input (81 rules) over-fit the
# trajectories' thin manifolds (checking RMSE ~100x the training RMSE, measured); 2 MFs
# generalise.
training:
  epochs: 30
  mfs: 2
  mf: gbellmf
  train: 4000
  check: 800
  seed: 0

# The comparison (definitions in tsla_tools.teacher.compare and in the report section):
# these controllers, then each teacher, then its student (the ANFIS); every one designed on
# the plant. A list of registered names, or a mapping name -> parameters.
comparison:
  controllers: [lqr]
  duration: 5.0             # per trial [s]
  settle_window: 0.5        # recovered: over the last 0.5 s |phi| <= 0.02 rad, |x| <= 0.05 m
  settle_phi: 0.02
  settle_x: 0.05
  bisection_steps: 8        # resolution: 1/256 of the search range
  phi_max: 1.0              # [rad]
  knock_target: pole
  knock_width: 0.1          # [s]
  knock_time: 0.5           # [s]
  knock_max: 2.0            # [N m]
  cost_initial: [0.0, 0.0, 0.15, 0.0]   # J case 1: phi_0 = 0.15 rad from rest
  cost_knock: 0.2           # J case 2: a 0.2 N m knock from rest

# The stages after the comparison (tsla_tools.teacher.stages); each section runs its stage
# (enabled: false turns it off).
#
# Students trained elsewhere, measured beside the study's own: the NMPC's DAgger student,
# built by one command, `tsla dagger --preset swing --out results-dagger` (the NMPC at
# track_margin 0.35 m, which swings the pole through from ~13 deg up; one student-driven
# iteration; README "The NMPC as the teacher"), and certified by `tsla roa certify
# --controller anfis --set model=results-dagger/student.json --phi-max 26 --n 1000 --out
# results-dagger/cert26`. A missing model is skipped with one line. certificates: `tsla roa
# certify` results quoted in the report (folders or certificate.json).
students:
  - name: dagger
    model: results-dagger/student.json
    teacher: nmpc
    v_max: 5.0
    claimed_phi_deg: 26.0     # certified 999/1000 over |phi0| <= 26 deg from rest (measured)
    certificates: [results-dagger/cert26]
  # The same student taught on for two iterations on the bench's plant (1 kHz, ip02; the
  # NMPC labels the measured state), by `make dagger-ip02`; certified on that plant. The
  # regions and timing stages measure it on their own plant (200 Hz, exact state).
  - name: dagger_ip02
    model: results-dagger-ip02/student.json
    teacher: nmpc
    v_max: 5.0
    claimed_phi_deg: 26.0
    certificates: [results-dagger-ip02/cert26]

# Regions of attraction of every controller above, measured as `tsla roa` measures them
# (offline core, IP02 actuator, track limit 0.5 m and end stops 5 cm beyond it; a swing
# through the bottom to the next upright counts), plus the NMPC with the parameters that
# taught the DAgger student (track_margin 0.35). Largest phi0 from rest by bisection of
# [0, phi_max]; the map over (phi0, phidot0) on the grid below. The NMPC takes ~20 s a
# trial (17 ms a decision): its 29 trials per limit are most of this stage's time.
regions:
  phi_max_deg: 90
  steps: 6                  # resolution 90/64 = 1.4 deg
  map: {phi_max_deg: 60, n_phi: 7, phidot_max: 2.0, n_phidot: 3}
  duration: 5.0
  settle_window: 0.5
  settle_phi_deg: 2.8648    # 0.05 rad from the nearest upright
  settle_x: 0.25
  controllers:
    nmpc: {v_max: [5.0, 10.0], params: {track_margin: 0.35}}

# Time per decision: each controller's compute on the states of its own run from rest.
timing:
  phi0_deg: 10.0
  duration: 2.0

# The student alone in the realtime graph at 1 kHz on the ip02 profile, from its claimed
# phi0 with a held start (needs ROS; tsla teacher --no-realtime skips it). The first
# student whose model exists runs: the one taught on that plant, else the DAgger student
# (whose certificate is for 200 Hz and the exact state: it falls there, measured), else
# the MPC-trained ANFIS at 5 V (from its region from rest).
realtime:
  student: [dagger_ip02, dagger, v5]
  rate_hz: 1000.0
  profile: ip02
  seconds: 10.0

# Swing-up from hanging (theta = 0) by the NMPC at +-5 V on the offline core, against the
# bound (upright within 5 s, peak |x| <= 0.3 m). A 4 s horizon (40 intervals of 0.1 s)
# sees the whole swing; the 0.2 m track margin keeps the cart's swing-up inside 0.3 m.
swingup:
  controller: nmpc
  params: {track_margin: 0.2, interval: 0.1}
  v_max: 5.0
  duration: 8.0
  upright_band_deg: 15.0
  bound_time: 5.0
  bound_peak_x: 0.3
