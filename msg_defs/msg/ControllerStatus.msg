# What a controller computed at a step: sliding variables, command, internal states.

std_msgs/Header header
uint64 step
string controller             # node name
string algorithm              # e.g. "khan"
string run_id                 # the run of the state it answers (PlantState.run_id)
bool active                   # true when this controller's command drives the plant
string[] channels             # per channel: the output it tracks
float64[] reference           # reference per channel
float64[] error               # tracked output minus reference, per channel
float64[] sliding_variable    # s per channel
float64[] command             # u it would apply (applied if active)
string[] internal_names
float64[] internal            # internal states of the law (integrators, memories)
string[] advisories           # sufficient conditions violated for the configured bounds
