# Robustness: ADCBC, ACBC and PD + gravity on the Sec. 5.2 plant under the effects of a real
# crane, each at a few levels.  Friction: Coulomb 1/5/10 % of the gravity torque at the start
# (G ≈ (1.8e5, 9.3e3) N·m); payload +50/100/200 % of m landing at 30 s, mid-move; delay 1/5/20 ms;
# sensor noise at a 16-bit encoder and at a coarse one; actuator lag 10/50/100 ms.
description: Robustness of the bound to friction, payload, delay, noise and actuator lag
params_file: ../sec52.yaml
runs:
  - name: adcbc/ideal
    label: ADCBC, ideal plant
    parameters:
      ac_controller: {controller_type: adcbc}
  - name: acbc/ideal
    label: ACBC, ideal plant
    parameters:
      ac_controller: {controller_type: acbc}
  - name: pd_gravity/ideal
    label: PD+gravity, ideal plant
    parameters:
      ac_controller: {controller_type: pd_gravity}
  - name: adcbc/friction_1pct
    label: ADCBC, friction 1pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {coulomb_friction: [1800.0, 93.0]}
  - name: adcbc/friction_5pct
    label: ADCBC, friction 5pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {coulomb_friction: [9000.0, 465.0]}
  - name: adcbc/friction_10pct
    label: ADCBC, friction 10pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {coulomb_friction: [18000.0, 930.0]}
  - name: acbc/friction_1pct
    label: ACBC, friction 1pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {coulomb_friction: [1800.0, 93.0]}
  - name: acbc/friction_5pct
    label: ACBC, friction 5pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {coulomb_friction: [9000.0, 465.0]}
  - name: acbc/friction_10pct
    label: ACBC, friction 10pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {coulomb_friction: [18000.0, 930.0]}
  - name: pd_gravity/friction_1pct
    label: PD+gravity, friction 1pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {coulomb_friction: [1800.0, 93.0]}
  - name: pd_gravity/friction_5pct
    label: PD+gravity, friction 5pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {coulomb_friction: [9000.0, 465.0]}
  - name: pd_gravity/friction_10pct
    label: PD+gravity, friction 10pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {coulomb_friction: [18000.0, 930.0]}
  - name: adcbc/payload_50pct
    label: ADCBC, payload 50pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {payload_mass: 100.0, payload_time: 30.0}
  - name: adcbc/payload_100pct
    label: ADCBC, payload 100pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {payload_mass: 200.0, payload_time: 30.0}
  - name: adcbc/payload_200pct
    label: ADCBC, payload 200pct
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {payload_mass: 400.0, payload_time: 30.0}
  - name: acbc/payload_50pct
    label: ACBC, payload 50pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {payload_mass: 100.0, payload_time: 30.0}
  - name: acbc/payload_100pct
    label: ACBC, payload 100pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {payload_mass: 200.0, payload_time: 30.0}
  - name: acbc/payload_200pct
    label: ACBC, payload 200pct
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {payload_mass: 400.0, payload_time: 30.0}
  - name: pd_gravity/payload_50pct
    label: PD+gravity, payload 50pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {payload_mass: 100.0, payload_time: 30.0}
  - name: pd_gravity/payload_100pct
    label: PD+gravity, payload 100pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {payload_mass: 200.0, payload_time: 30.0}
  - name: pd_gravity/payload_200pct
    label: PD+gravity, payload 200pct
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {payload_mass: 400.0, payload_time: 30.0}
  - name: adcbc/delay_1ms
    label: ADCBC, delay 1ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {measurement_delay_steps: 1}
  - name: adcbc/delay_5ms
    label: ADCBC, delay 5ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {measurement_delay_steps: 5}
  - name: adcbc/delay_20ms
    label: ADCBC, delay 20ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {measurement_delay_steps: 20}
  - name: acbc/delay_1ms
    label: ACBC, delay 1ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {measurement_delay_steps: 1}
  - name: acbc/delay_5ms
    label: ACBC, delay 5ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {measurement_delay_steps: 5}
  - name: acbc/delay_20ms
    label: ACBC, delay 20ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {measurement_delay_steps: 20}
  - name: pd_gravity/delay_1ms
    label: PD+gravity, delay 1ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {measurement_delay_steps: 1}
  - name: pd_gravity/delay_5ms
    label: PD+gravity, delay 5ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {measurement_delay_steps: 5}
  - name: pd_gravity/delay_20ms
    label: PD+gravity, delay 20ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {measurement_delay_steps: 20}
  - name: adcbc/noise_encoder16
    label: ADCBC, noise encoder16
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {position_noise_std: [0.0001, 0.0001], velocity_noise_std: [0.001, 0.001], encoder_resolution: [9.6e-05, 9.6e-05]}
  - name: adcbc/noise_coarse
    label: ADCBC, noise coarse
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {position_noise_std: [0.001, 0.001], velocity_noise_std: [0.01, 0.01]}
  - name: acbc/noise_encoder16
    label: ACBC, noise encoder16
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {position_noise_std: [0.0001, 0.0001], velocity_noise_std: [0.001, 0.001], encoder_resolution: [9.6e-05, 9.6e-05]}
  - name: acbc/noise_coarse
    label: ACBC, noise coarse
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {position_noise_std: [0.001, 0.001], velocity_noise_std: [0.01, 0.01]}
  - name: pd_gravity/noise_encoder16
    label: PD+gravity, noise encoder16
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {position_noise_std: [0.0001, 0.0001], velocity_noise_std: [0.001, 0.001], encoder_resolution: [9.6e-05, 9.6e-05]}
  - name: pd_gravity/noise_coarse
    label: PD+gravity, noise coarse
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {position_noise_std: [0.001, 0.001], velocity_noise_std: [0.01, 0.01]}
  - name: adcbc/lag_10ms
    label: ADCBC, lag 10ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {actuator_time_constant: [0.01, 0.01]}
  - name: adcbc/lag_50ms
    label: ADCBC, lag 50ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {actuator_time_constant: [0.05, 0.05]}
  - name: adcbc/lag_100ms
    label: ADCBC, lag 100ms
    parameters:
      ac_controller: {controller_type: adcbc}
      ac_sim: {actuator_time_constant: [0.1, 0.1]}
  - name: acbc/lag_10ms
    label: ACBC, lag 10ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {actuator_time_constant: [0.01, 0.01]}
  - name: acbc/lag_50ms
    label: ACBC, lag 50ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {actuator_time_constant: [0.05, 0.05]}
  - name: acbc/lag_100ms
    label: ACBC, lag 100ms
    parameters:
      ac_controller: {controller_type: acbc}
      ac_sim: {actuator_time_constant: [0.1, 0.1]}
  - name: pd_gravity/lag_10ms
    label: PD+gravity, lag 10ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {actuator_time_constant: [0.01, 0.01]}
  - name: pd_gravity/lag_50ms
    label: PD+gravity, lag 50ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {actuator_time_constant: [0.05, 0.05]}
  - name: pd_gravity/lag_100ms
    label: PD+gravity, lag 100ms
    parameters:
      ac_controller: {controller_type: pd_gravity}
      ac_sim: {actuator_time_constant: [0.1, 0.1]}
# The sweep the report is built on: each controller at the baseline and at every level of each
# effect (run <controller>/<level>).  The report judges the bound on the true error and names,
# per effect, the first level where the guaranteed controller's bound breaks; one figure per
# effect (<effect>.png, .svg) and one of the guaranteed law against its fall-back where it broke.
sweep:
  controllers: {adcbc: ADCBC, acbc: ACBC, pd_gravity: PD+gravity}
  guaranteed: adcbc
  fallback: pd_gravity   # the law GuardedLaw hands control to near the bound
  baseline: {ideal: ideal}
  effects:
    - name: friction
      title: Coulomb friction, share of the gravity torque at the start
      levels: {friction_1pct: 1 %, friction_5pct: 5 %, friction_10pct: 10 %}
    - name: payload
      title: Payload landing at 30 s, share of the container mass m
      levels: {payload_50pct: +50 %, payload_100pct: +100 %, payload_200pct: +200 %}
    - name: delay
      title: Measurement delay, unknown to the controller
      levels: {delay_1ms: 1 ms, delay_5ms: 5 ms, delay_20ms: 20 ms}
    - name: noise
      title: 'Sensor noise: 16-bit encoder (σq 1e-4 rad, σv 1e-3 rad/s), coarse (σq 1e-3 rad, σv 1e-2 rad/s)'
      levels: {noise_encoder16: 16-bit, noise_coarse: coarse}
    - name: lag
      title: Actuator lag, first-order time constant T
      levels: {lag_10ms: 10 ms, lag_50ms: 50 ms, lag_100ms: 100 ms}
