# The Sec. 5.2 task over a class of plants: every sinusoidal uncertainty with amplitudes up
# to twice the paper's, frequencies 0.2–5 rad/s and any phase, boom masses within ±5 %,
# and any initial deviation inside 0.9·ϑ0.  Scenario 0 is the paper's run (config/sec52.yaml,
# its uncertainty written as the sinusoidal profile).  ac_certify draws the others;
# ac_tune searches the gains below.
description: Sec. 5.2 uncertainty class, ADCBC with the paper's gains
params_file: ../sec52.yaml
scenarios: 1000
seed: 20260523
fixed:
  ac_sim:
    uncertainty_profile: sinusoidal
randomised:
  ac_sim:
    uncertainty_amplitude:           # (a_m, a_L, a_l): up to 2× the paper's (0.02, 0.02, 0.01)
      uniform: [[0.0, 0.0, 0.0], [0.04, 0.04, 0.02]]
      nominal: [0.02, 0.02, 0.01]
    uncertainty_frequency:           # (ω_m, ω_L, ω_l) [rad/s]
      uniform: [[0.2, 0.2, 0.2], [5.0, 5.0, 5.0]]
      nominal: [1.0, 1.0, 1.0]
    uncertainty_phase:               # (φ_m, φ_L, φ_l) [rad]: any phase
      uniform: [[0.0, 0.0, 0.0], [6.283185307179586, 6.283185307179586, 6.283185307179586]]
      nominal: [0.0, 0.7853981633974483, 1.0471975511965976]
    boom_mass_scale:                 # (s1, s2): boom masses ±5 %
      uniform: [[0.95, 0.95], [1.05, 1.05]]
      nominal: [1.02, 1.01]
    initial_position_deg:            # q(0) = P(0) + u·0.9·ϑ0, u uniform in [−1, 1] per joint
      around_reference: 0.9
      nominal: [10.0, 118.0]
tune:
  sampler: tpe
  objective: quantile                # maximise the 5 % quantile of the margin 1 − max|e|/ϑ
  quantile: 0.05
  scenarios_per_trial: 64
  gains:                             # the bound (ϑ0, ϑ∞, λ) is the task's, never searched
    servo_gain: [1.0, 20.0]          # ξ, per joint
    kappa: [0.01, 2.0]               # κ
    adaptation_gain: [0.01, 1.0]     # k1
    adaptation_decay: [0.1, 10.0]    # k2 (k2·dt < 1 holds up to 1000 at dt = 1 ms)
    phi: [0.001, 0.1]                # φ
  log: [kappa, adaptation_gain, adaptation_decay, phi]
  limits:
    # N·m: 20 % below ac_sim's clip (1e6, 1e5); the paper's run peaks at 1.9e5 / 9.3e3, but
    # with q(0) near 0.9·ϑ0 its gains reach the clip.
    max_abs_u: [8.0e+5, 8.0e+4]
    # N·m/s: a tenth of SMC's chattering (5.5e7, README); the paper's run: 4.3e3 / 1.6e2.
    tv_u: [5.0e+6, 5.0e+5]
