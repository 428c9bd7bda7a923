defaults: {file: defaults.yaml}
env: hopper
