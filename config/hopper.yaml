# rcfd configuration for hopper (gym v2 / D4RL). Read by `rcfd train --config`.
# Every training key and its default is in defaults.yaml; set a key here (in its section) to
# override it for hopper, e.g.
#   iql:
#     beta: 10.0
defaults: defaults.yaml
env: hopper                # environment the policy is evaluated in (must match the bag)
riql:
  # RIQL's per-task values for hopper-medium-replay-v2 (RIQL_config.py::get_config, YangRui2015/RIQL
  # at cc07d81): the cell of the log's corruption replaces huber_sigma, quantile and num_critics
  per_corruption:
    random:
      obs: {huber_sigma: 0.1, quantile: 0.25, num_critics: 3}
      act: {huber_sigma: 0.1, quantile: 0.25, num_critics: 5}
      rew: {huber_sigma: 1.0, quantile: 0.25, num_critics: 3}
      dyn: {huber_sigma: 1.0, quantile: 0.5, num_critics: 5}
    adversarial:
      obs: {huber_sigma: 1.0, quantile: 0.25, num_critics: 5}
      act: {huber_sigma: 1.0, quantile: 0.25, num_critics: 5}
      rew: {huber_sigma: 0.1, quantile: 0.25, num_critics: 5}
      dyn: {huber_sigma: 1.0, quantile: 0.5, num_critics: 5}
edac:
  num_critics: 50          # EDAC paper and CORL's hopper/medium_replay_v2.yaml: N = 50 (eta 1.0)
