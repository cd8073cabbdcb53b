# The signals of plant model "abs" (plant_sim.abs.AntilockBrake) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_x1
float64 state_x2
float64 state_x3
float64 state_distance
float64 output_slip           # [1]
float64 output_speed          # [m/s]
float64 output_wheel_speed    # [m/s]
float64 output_brake_torque   # [N m]
float64 output_distance       # [m]
float64 input_brake_torque    # [N m]
float64 disturbance_road
