# rcfd configuration for walker2d (gym v2 / D4RL). Read by `rcfd train --config`.
# Every training key and its default is in defaults.yaml; set a key here (in its section) to
# override it for walker2d, e.g.
#   iql:
#     beta: 10.0
defaults: defaults.yaml
env: walker2d                # environment the policy is evaluated in (must match the bag)
riql:
  # RIQL's per-task values for walker2d-medium-replay-v2 (RIQL_config.py::get_config, YangRui2015/RIQL
  # at cc07d81): the cell of the log's corruption replaces huber_sigma, quantile and num_critics
  per_corruption:
    random:
      obs: {huber_sigma: 0.1, quantile: 0.25, num_critics: 5}
      act: {huber_sigma: 0.5, quantile: 0.1, num_critics: 5}
      rew: {huber_sigma: 3.0, quantile: 0.1, num_critics: 5}
      dyn: {huber_sigma: 1.0, quantile: 0.25, num_critics: 3}
    adversarial:
      obs: {huber_sigma: 1.0, quantile: 0.25, num_critics: 5}
      act: {huber_sigma: 1.0, quantile: 0.1, num_critics: 5}
      rew: {huber_sigma: 3.0, quantile: 0.1, num_critics: 5}
      dyn: {huber_sigma: 1.0, quantile: 0.25, num_critics: 5}
