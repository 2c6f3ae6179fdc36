# A new Q_risk checkpoint, agent -> controller on /bresa/critic.
std_msgs/Header header      # stamp: when it was exported
string path                 # the TorchScript critic file, readable by the controller
uint64 version              # increases with each update; the controller ignores one not newer than its own
