# The reflex fired on action seq: controller -> agent on /bresa/reflex (Algorithm 1, line 12).
std_msgs/Header header      # stamp: when the reflex fired
uint64 seq                  # the ActionCommand whose minor action tripped the reflex
float64 risk                # eps_risk = Q_risk(s, a_hat), above eps_safe
float64[4] minor_action     # a_hat = (dx, dy, K1, K2): the minor action that was not executed
float64[4] executed_action  # a': the part of the action executed before the reflex
