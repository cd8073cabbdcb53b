# Control input for plant step `step`, answering PlantState.step.

std_msgs/Header header        # stamp: simulation time of the state it answers
uint64 step
string controller             # name of the node that computed it
string run_id                 # the run of the state it answers (PlantState.run_id)
string[] input_names
float64[] input               # u, model units (the plant applies its own limits)
