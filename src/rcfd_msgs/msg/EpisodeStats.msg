# Summary of one finished episode (sim_node, rcfd/episode).
Header header
uint32 episode
float64 return_value        # undiscounted sum of rewards
uint32 length               # steps
float64 normalized_score    # D4RL normalised score: 100 (R - random) / (expert - random)
bool terminated             # MDP termination (fell)
bool truncated              # time limit reached
