# The signals of plant model "underwater_vehicle" (plant_sim.examples.UnderwaterVehicle) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_x
float64 state_dx
float64 output_x              # [m]
float64 output_dx             # [m/s]
float64 input_force           # [N]
