# The signals of plant model "two_input" (plant_sim.examples.TwoInput) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_x1
float64 state_x2
float64 output_x1             # [1]
float64 output_x2             # [1]
float64 input_u1              # [1]
float64 input_u2              # [1]
