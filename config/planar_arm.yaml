# rcfd configuration for the planar arm (config/robots/planar_arm.yaml, docs/robot_spec.md). Read
# by `rcfd train --config`. Every training key and its default is in defaults.yaml.
defaults: defaults.yaml
env: robots/planar_arm.yaml  # the robot spec, relative to this file (must be the bag's robot)
train:
  eval_every: 5000           # episodes are 200 steps: evaluations are cheap
