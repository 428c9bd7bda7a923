# One environment transition (s, a, r, s'), as logged to rcfd/transitions and stored in bags.
# Observation and action layouts are named by the bag's DatasetInfo message.
Header header
uint32 episode            # episode index within the log, from 0
uint32 step               # step index within the episode, from 0
float32[] observation     # s, DatasetInfo.observation_names order
float32[] action          # a, DatasetInfo.action_names order (clipped to the action bounds)
float32 reward            # r
float32[] next_observation  # s'
bool terminal             # s' is an MDP terminal state (no bootstrapping)
bool timeout              # the episode was cut by the time limit after this step (not an MDP end)
