# Latched status of the supervisor (transient_local). Foxglove's State Transitions panel
# shows the names of the uint8 constants.

uint8 STATE_UNCONFIGURED = 0
uint8 STATE_STANDBY = 1
uint8 STATE_ACTIVE = 2
uint8 STATE_FAILED = 3

std_msgs/Header header
uint64 step
string active_controller
uint8 active_state
string[] controllers
uint8[] controller_states     # one of the STATE_* constants per controller
string last_event             # human-readable description of the last switch or fault
