# One high-level action a = (dp, K1, K2), agent -> controller on /bresa/action (Algorithm 1, line 5).
std_msgs/Header header      # stamp: when the agent decided; frame_id: the task plane's frame
uint64 seq                  # the action's number; the controller echoes it in ReflexEvent and ActionResult
float64[2] dp               # m, the end effector's displacement in the task plane
float64 k1                  # N/m, stiffness along the first task axis
float64 k2                  # N/m, stiffness along the second task axis
bool recovery               # true when a comes from the recovery policy pi_rec, not the task policy
uint32 segment_every        # report the execution in segments of this many minor actions (0: none)
