# The identified MS150 Mk2 DC motor (Khan 2003, eq. 7.1) as a plant node.
# Use: ros2 run hosm_ros motor_plant --ros-args --params-file motor_plant.yaml
motor_plant:
  ros__parameters:
    mode: lockstep            # lockstep | realtime
    duration: 0.0             # s of sim time; 0 runs until stopped
    dt: 0.001                 # control period [s] (the rig's dSPACE loop, chosen)
    substeps: 2               # RK4 sub-steps per period (h*lambda_max = 0.064: error ~1e-9)
    integrator: rk4
    voltage_limit: 10.0       # [V], the D/A range of the rig
    load_gain: 0.5            # [V/s per N mm] (chosen; see plant_sim.motor)
    load_torque: 0.0          # [N mm], eddy-current brake, live
