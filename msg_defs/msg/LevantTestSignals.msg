# The signals of plant model "levant_test" (plant_sim.examples.LevantTest) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_s
float64 state_ds
float64 state_f
float64 output_s              # [1]
float64 output_ds             # [1]
float64 output_f              # [1]
float64 input_u               # [1]
