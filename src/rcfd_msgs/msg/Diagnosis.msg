# What the policy node saw and did for one JointState message.
Header header               # stamp of the JointState it answers
ChannelDiagnosis[] channels
float32[] causal_features   # c from the CausalVAE encoder
uint32 num_repaired
bool fallback               # true when the safe command was published instead of the policy's
float32 compute_time_us     # diagnose + repair + disentangle + act
