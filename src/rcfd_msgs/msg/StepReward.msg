# Reward of one environment step (sim_node, rcfd/reward). The step ended in the JointState with
# the same header stamp, so a recorder pairs rewards with states by stamp, never by arrival time.
Header header     # stamp of the JointState the step produced (s')
uint32 episode    # episode index, from 0
uint32 step       # step index within the episode, from 0
float64 reward
bool terminal     # s' is an MDP terminal state (no bootstrapping)
bool timeout      # the time limit cut the episode after this step (not an MDP end)
