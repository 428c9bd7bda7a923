defaults: defaults.yaml
env: hopper
train: [1, 2]
iql: 3
