# IQL's learning curves on the paper-size logs (bags/<robot>-replay-paper.bag, the sample counts of
# the paper's Table A1), clean, with rewards as logged and with the IQL paper's reward
# normalisation: where the curve flattens decides the budget of the paper-scale tables, and the
# pair decides iql.normalize_reward's default.
#   rcfd sweep run sweeps/curves.yaml; rcfd sweep report sweeps/curves.yaml
name: curves
results: docs/results/sweeps/curves.jsonl
work: runs/sweeps/curves
run: {eval_every: 10000, eval_episodes: 10}
slurm: {cpus: 1, time: "01:30:00"}
variants:
  raw: {}
  reward_norm: {iql: {normalize_reward: true}}
axes:
  robot: [hopper, halfcheetah, walker2d]
  log: replay-paper
  element: none
  algo: iql
  variant: [raw, reward_norm]
  seed: 0
  steps: 200000
grids:
  - {}
  # walker2d's pair differs most on seed 0 (final 48.2 against 64.6; the last five evaluations
  # 46.9 against 77.1): a second seed of both
  - {robot: walker2d, seed: 1}
report:
  out: docs/results/sweeps
  title: "IQL's learning curves on the paper-size logs"
  description: >-
    IQL (config/<robot>.yaml; states standardised) on each robot's paper-size SAC replay log
    (hopper 200,920, halfcheetah 101,000 and walker2d 200,000 transitions), clean; 200,000 gradient
    steps, evaluated every 10,000 over 10 episodes; `raw`: rewards as logged, `reward_norm`:
    rewards x 1000 / (max - min episode return). Normalised score of the final evaluation.
  tables:
    - {title: "Normalised score at 200k steps", rows: [robot], columns: variant, metric: final_normalized,
       order: {variant: [raw, reward_norm], robot: [hopper, walker2d, halfcheetah]}}
    - {title: "Training steps per second (one thread, evaluations included)", rows: [robot], columns: variant,
       metric: steps_per_s, digits: 1, order: {variant: [raw, reward_norm], robot: [hopper, walker2d, halfcheetah]}}
  plots:
    - {file: curves-iql.png, title: "IQL on the paper-size logs: learning curves", panels: [robot], series: variant}
