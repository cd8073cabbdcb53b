# The signals of plant model "ic_engine" (plant_sim.engine.ICEngine) by name,
# published on plant/signals beside plant/state with the same stamp and step, for viewers that
# plot a field by its name (Foxglove, PlotJuggler). Written from the model by
# tools/gen_signal_msgs.py: do not edit.

std_msgs/Header header        # stamp: simulation time of the state (PlantState.header)
uint64 step                   # PlantState.step
string run_id                 # PlantState.run_id
float64 state_n               # "N"
float64 state_pm              # "Pm"
float64 output_n              # [rad/s] "N"
float64 output_pm             # [bar] "Pm"
float64 output_speed_rpm      # [rpm]
float64 input_throttle_flow   # [g/s]
float64 disturbance_load_torque
float64 disturbance_appliance_power
