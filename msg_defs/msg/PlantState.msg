# State of a simulated plant after integrating step `step` (published by the plant node).
# In lockstep mode, the plant waits for the ControlCommand with the same `step` before
# integrating the next control period.

std_msgs/Header header        # stamp: simulation time of this state
uint64 step                   # index k of this state; the command for step k drives k -> k+1
string plant                  # model name, e.g. "motor"
string mode                   # "lockstep" or "realtime"
string run_id                 # the run this plant belongs to: its controllers and supervisor answer
                              # only states of their run, and it takes only commands of its run
bool final                    # last state of the run: no command is expected for it

string[] state_names
float64[] state               # x(t_k), model units
string[] output_names
float64[] output              # y(t_k) = h(x), model units (+ measurement noise if enabled)
string[] input_names
float64[] input               # u applied over the last period (after limits)
string[] disturbance_names
float64[] disturbance         # disturbances in force over the last period

# Command bookkeeping since the start of the run
uint64 commands_missed        # realtime: periods in which the command for the step had not arrived
uint64 commands_late          # realtime: commands that arrived after their step had passed
uint64 commands_rejected      # commands refused (non-finite or wrong size); the previous input was held

# Timing (appended: bags recorded before it have no such field; readers take it as unknown)
float64 lateness              # realtime: wall-clock seconds by which this state was published after it
                              # was due (start + step * dt); lockstep: 0
