# rcfd configuration for halfcheetah (gym v2 / D4RL). Read by `rcfd train --config`.
# Every key is optional; the value shown is the default. Units: steps are gradient steps,
# learning rates per step, rates and weights dimensionless.
env: halfcheetah              # environment the policy is evaluated in (must match the bag)

train:
  batch_size: 256          # transitions per gradient step [256]
  eval_every: 10000        # gradient steps between in-process evaluations; 0 = only at the end [10000]
  eval_episodes: 10        # episodes per evaluation [10]
  eval_seed: 42            # every evaluation starts from the same initial states [42]
  checkpoint_every: 10000  # gradient steps between checkpoints in the run folder [10000]
  log_every: 1000          # gradient steps between rows of log.csv [1000]

bc:                        # behaviour cloning, deterministic tanh actor
  hidden: [256, 256]       # hidden layer widths [256, 256]
  lr: 3.0e-4               # Adam learning rate [3e-4]
  normalize_obs: false     # standardise observations with the dataset's mean/std [false]

iql:                       # Implicit Q-Learning (CORL settings, deterministic actor)
  hidden: [256, 256]       # widths of Q, V and actor [256, 256]
  lr: 3.0e-4               # Adam learning rate of Q, V and actor [3e-4]
  gamma: 0.99              # discount [0.99]
  tau: 0.005               # Polyak rate of the Q target [0.005]
  expectile: 0.7           # expectile of the value regression [0.7]
  beta: 3.0                # inverse temperature of the advantage weights [3.0]
  max_weight: 100.0        # clamp of exp(beta * advantage) [100]
  num_critics: 2           # twin critics [2]
  normalize_obs: false     # the IQL baseline of the RIQL repository does not normalise [false]
  actor_lr_steps: 0        # cosine schedule length of the actor's lr; 0 = the run's --steps [0]

riql:                      # Robust IQL (Yang et al., ICLR 2024; RIQL_config.py defaults)
  hidden: [256, 256]       # [256, 256]
  lr: 3.0e-4               # [3e-4]
  gamma: 0.99              # [0.99]
  tau: 0.005               # [0.005]
  expectile: 0.7           # [0.7]
  beta: 3.0                # [3.0]
  max_weight: 100.0        # [100]
  num_critics: 5           # Q ensemble size N [5]
  quantile: 0.25           # alpha: V regresses on the alpha-quantile of the target ensemble [0.25]
  huber_sigma: 1.0         # critic loss huber(d; sigma), threshold 1/sigma^2 (code parameterisation) [1.0]
  clip_target: true        # clamp the TD target to [-100, 1000] [true]
  normalize_obs: true      # standardise observations with the (corrupted) data's statistics [true]
  actor_lr_steps: 0        # 0 = the run's --steps [0]

edac:                      # EDAC (An et al., 2021; the RIQL repository's EDAC.py settings)
  hidden: [256, 256]       # widths of actor and critics [256, 256]
  lr: 3.0e-4               # Adam learning rate of actor, critics and temperature [3e-4]
  gamma: 0.99              # [0.99]
  tau: 0.005               # [0.005]
  num_critics: 10          # critic ensemble size N [10]
  eta: 1.0                 # weight of the ensemble-diversity term [1.0]
  normalize_obs: false     # the attacker EDAC of RIQL is trained on raw observations [false]

cql:                       # CQL(H) with importance-sampled logsumexp (Kumar et al., 2020)
  hidden: [256, 256]       # widths of actor and critics [256, 256]
  critic_lr: 3.0e-4        # [3e-4]
  actor_lr: 1.0e-4         # [1e-4]
  alpha_lr: 3.0e-4         # temperature learning rate [3e-4]
  gamma: 0.99              # [0.99]
  tau: 0.005               # [0.005]
  cql_alpha: 5.0           # weight of the conservative term [5.0]
  n_actions: 10            # sampled actions per source: random, pi(s), pi(s') [10]
  temperature: 1.0         # logsumexp temperature [1.0]
  normalize_obs: false     # [false]
