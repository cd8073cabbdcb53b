# The signals of plant model "genset" (plant_sim.engine.Genset) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_x1
float64 state_x2
float64 output_speed_deviation # [rpm]
float64 output_speed          # [rpm]
float64 input_duty_deviation  # [1]
float64 disturbance_load
