# How action seq ended: controller -> agent on /bresa/action_result (Algorithm 1, lines 13-16).
uint8 TARGET_REACHED=0
uint8 TIMEOUT=1
uint8 REFLEX=2
uint8 VIOLATION=3
uint8 SUCCESS=4
uint8 ERROR=5
uint8 REJECTED=6

std_msgs/Header header      # stamp: when the action ended
uint64 seq                  # the ActionCommand this answers
float64[4] executed_action  # a': what was executed (Sec. III-C), the action the agent stores
float64[12] state           # s': the state after the action
bool cost                   # c: the constraint was violated
bool success                # the task was solved
uint8 reason                # one of the constants above
uint32 minor_steps          # minor actions executed (0 when the reflex fires on the first one)
string error                # what went wrong, for ERROR or REJECTED
float64[] segments          # k rows of (s_hat[12], a_hat[4], s_hat'[12], c, success, continued, next a_hat[4])
