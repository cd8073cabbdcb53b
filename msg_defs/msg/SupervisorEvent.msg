# One thing the supervisor did or saw: a switch request and its outcome, a switch, a fault.
# The KIND_* block stands right above kind, so that Foxglove names its values.

std_msgs/Header header        # sim time of the plant step when it happened
uint64 step
uint8 KIND_REQUEST = 0        # a switch was asked for (service, parameter or schedule)
uint8 KIND_REFUSED = 1        # ... and refused (reason)
uint8 KIND_SWITCH = 2         # a controller took over at effective_step (bump measured)
uint8 KIND_FAULT = 3          # the active controller failed (reason); a fallback follows
uint8 KIND_RECOVERED = 4      # a failed controller answers again (standby)
uint8 kind
string source                 # service | parameter | schedule | fault
string from_controller
string to_controller
bool bumpless
uint64 effective_step
float64 bump                  # max_i |u_i(k) - u_i(k-1)| at the switch
string reason
