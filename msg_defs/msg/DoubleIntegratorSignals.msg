# The signals of plant model "double_integrator" (plant_sim.examples.DoubleIntegrator) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_y
float64 state_dy
float64 output_y              # [1]
float64 output_dy             # [1]
float64 input_u               # [1]
float64 disturbance_force
