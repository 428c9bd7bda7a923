# hopper with the duplicate-state check on: the GCAN trains on, calibrates with and repairs by
# the two logged copies of each state, which the RIQL corruption protocol leaves clean. The
# shipped demo bundle (bags/hopper-rcfd.rcfd) is trained with it; see bags/README.md.
defaults: defaults.yaml
env: hopper
rcfd:
  duplicates: true
