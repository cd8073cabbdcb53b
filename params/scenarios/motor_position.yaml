# The default scenario (make demo): DC motor position steps with Khan's law, thesis gains.
scenario:
  name: motor_position
  description: >
    Identified MS150 Mk2 DC motor (Khan 2003, §7.2) under Khan's output-feedback 2-sliding law
    (u0 = 0.21, lambda = 1.4 u0, k = 0.41, W = 0.1), position steps 0 -> 200 -> 100 -> 0 deg
    relative to the start, in lockstep at 1 kHz.
  mode: lockstep
  duration: 6.0
  record:
    storage: mcap
    compression: zstd
  nodes:
    - executable: motor_plant
      params_files: [motor_plant.yaml]
    - executable: controller
      params_files: [khan_motor_position.yaml]
      parameters:
        reference_times: [0.0, 2.0, 4.0]
        reference_values: [5.90256, 2.95128, 0.0]   # 200, 100, 0 deg at 33.8836 deg/V
