# The signals of plant model "tanks_rig" (plant_sim.tanks.TanksRig) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_h1
float64 state_h2
float64 output_h1             # [cm]
float64 output_h2             # [cm]
float64 output_h1_digits      # [digits]
float64 output_h2_digits      # [digits]
float64 input_q1              # [cm^3/s]
float64 input_q2              # [cm^3/s]
float64 disturbance_leak1
float64 disturbance_leak2
