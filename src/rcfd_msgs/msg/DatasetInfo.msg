# Describes a transition log; the first message of every rcfd bag (topic rcfd/dataset_info).
Header header
string env                  # environment name, e.g. "hopper"
string[] observation_names  # "<joint>/position", "<joint>/velocity", ...
string[] action_names       # actuated joints, in command order
float32[] action_low        # per action dimension, SI units of the actuator input
float32[] action_high
string producer             # how the data was produced (command line, seed, policy)
string rcfd_version
