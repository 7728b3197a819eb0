# A small scenario for the test suite: the same pipeline as paper.yaml, shorter (same schema).
name: tiny
plant:
  rate_hz: 200.0
  substeps: 5
  actuator.kind: ideal
  initial_state: [0.0, 0.0, 3.141592653589793, 0.0]
controllers: [lqr, anfis]
stage1:
  - name: lqr_knocks_noise
    duration: 5.0
    impulse: {target: pole, magnitude: 0.03, width: 0.1, times: [1.0, 3.0]}
    noise: {enabled: true, target: pole, power: 1.0e-4, ts: 0.01, seed: 1, start: 0.0}
training: {epochs: 20, mfs: 2, mf: gbellmf, train: 500, check: 91, seed: 0}
tests:
  impulse: {target: pole, time: 1.0, width: 0.1, magnitudes: [30], unit: 0.001, duration: 5.0}
metrics: {settling_fraction: 0.02}
robustness: {enabled: false}
