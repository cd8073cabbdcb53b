# The signals of plant model "motor" (plant_sim.motor.DCMotor) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_theta
float64 state_omega
float64 state_current
float64 output_theta          # [V]
float64 output_omega          # [V]
float64 output_theta_deg      # [deg]
float64 output_speed_rpm      # [rpm]
float64 input_voltage         # [V]
float64 disturbance_load_torque
