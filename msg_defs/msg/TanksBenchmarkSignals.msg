# The signals of plant model "tanks_benchmark" (plant_sim.tanks.TanksBenchmark) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_h1
float64 state_h2
float64 output_h1             # [1]
float64 output_h2             # [1]
float64 input_q1              # [1]
float64 input_q2              # [1]
