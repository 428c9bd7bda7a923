# rcfd configuration for halfcheetah (gym v2 / D4RL). Read by `rcfd train --config`.
# Every training key and its default is in defaults.yaml; set a key here (in its section) to
# override it for halfcheetah, e.g.
#   iql:
#     beta: 10.0
defaults: defaults.yaml
env: halfcheetah                # environment the policy is evaluated in (must match the bag)
