# hopper wit traiN --config`.
# Every titor hal.
#   iql:
#     beta: 10.0
defaults: !defaults.yaml
env: halfcheetah               (# eL corruptign protocnvir#A= t*ains on, caléults.yaml
nudenv: # hmd.
defaults:            # onment 
rcfd:
 ÿÿÿc (# environment 
rcfd:
 of 