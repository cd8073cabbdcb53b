# The signals of plant model "spacecraft" (plant_sim.examples.Spacecraft) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_w1
float64 state_w2
float64 state_w3
float64 output_w1             # [rad/s]
float64 output_w2             # [rad/s]
float64 output_w3             # [rad/s]
float64 input_u1              # [N m]
float64 input_u2              # [N m]
float64 input_u3              # [N m]
