# DC motor speed control with Khan's law (Khan 2003, §7.3, eq. 7.12): s = omega - omega_r.
scenario:
  name: motor_speed
  description: >
    Identified MS150 Mk2 DC motor, speed steps 0 -> 1000 -> 1500 -> 500 rpm with the thesis
    gains (u0 = 0.21, lambda = 1.4 u0, k = 0.41, W = 0.1) and a 10 N mm load torque. The mean
    output of Khan's law is about u0, so speeds that need more than u0 = 0.21 V in steady state
    (above about 1550 rpm with this load) are out of its reach (ALGORITHMS.md §5).
  mode: lockstep
  duration: 6.0
  record:
    storage: mcap
    compression: zstd
  nodes:
    - executable: motor_plant
      params_files: [motor_plant.yaml]
      parameters:
        load_torque: 10.0
    - executable: controller
      params_files: [khan_motor_speed.yaml]
      parameters:
        reference_times: [0.0, 2.0, 4.0]
        reference_values: [2.8406, 4.2610, 1.4203]   # 1000, 1500, 500 rpm at 352.03 rpm/V
