# Ground truth written by `rcfd corrupt` for each corrupted transition.
Header header
uint32 index                # transition index in the log (order of Transition messages)
string field                # "observation", "action", "reward" or "next_observation"
string mode                 # "random" or "adversarial"
uint32[] dims               # corrupted dimensions of that field
float32[] clean_values      # values before corruption, one per entry of dims
float32[] corrupted_values  # values after corruption, one per entry of dims
