# What fault_injector_node is doing right now (ground truth for online detection scores).
Header header
string[] channels           # affected observation channels; empty = no fault
string kind                 # "none", "bias", "noise", "stuck", "dropout", "adversarial", ...
float32 magnitude           # in units of the channel's dataset standard deviation
