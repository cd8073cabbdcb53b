# Latched status of the supervisor (transient_local).
#
# Foxglove (State Transitions, Plot, Raw Messages) names a value by the block of constants
# right above its field, if no field of another type comes between: so the STATE_* block
# stands right above active_state. It names nothing in an array (controller_states[i]).

std_msgs/Header header
uint64 step
string active_controller
uint8 STATE_UNCONFIGURED = 0
uint8 STATE_STANDBY = 1
uint8 STATE_ACTIVE = 2
uint8 STATE_FAILED = 3
uint8 active_state            # the active controller's state: one of the STATE_* constants
string[] controllers
uint8[] controller_states     # one of the STATE_* constants per controller
string last_event             # human-readable description of the last switch or fault
