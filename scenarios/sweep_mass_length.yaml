# Stability region of each controller over pole mass x pole length.
#
# 41 x 41 grid of factors of the nominal values (CTMS, errata: m = 0.2 kg, l = 0.3 m), from
# x0.25 to x2. The pendulum stays a uniform rod: its inertia follows I = m l^2 / 3, i.e.
# I = 0.006 kg m^2 x k_m k_l^2 (as robustness.scaled_pendulum). Every controller is
# designed on the NOMINAL plant; only the plant is perturbed. Each case: upright at rest,
# the robustness study's knock on the pole, 10 s at 200 Hz (5 RK4 sub-steps), ideal
# actuator, +-1 m track (the verdict: stable / tripped / diverged, first failure wins).
#
#   tsla sweep scenarios/sweep_mass_length.yaml --out results/sweep_mass_length
name: mass_length
mode: grid
parameters:
  model.pole_mass: {scale: [0.25, 2.0], count: 41}
  model.pole_length: {scale: [0.25, 2.0], count: 41}
inertia: rod
controllers: [lqr, pid, pi]
disturbance:
  impulse: {target: pole, magnitude: 0.3, width: 0.1, time: 1.0}
duration: 10.0
rate_hz: 200.0
substeps: 5
track_limit: 1.0
format: parquet
