# The paper's Figure 4: corruption rates 0.1 to 0.5 on walker2d, each element corrupted at random
# (scale 1.0, RIQL's protocol, corruption seed 0), IQL, RIQL and RCFD at 20,000 steps, seeds 0-2
# in turn (a smaller budget than the tables, stated in the report). walker2d has no paper-size log
# (bags/README.md), so this runs on the shipped walker2d medium-replay log (50,000 transitions of
# a SAC run that reached an evaluation return of 1,523).
#   rcfd sweep run sweeps/rates.yaml -j 2; rcfd sweep report sweeps/rates.yaml
name: rates
results: docs/results/sweeps/rates.jsonl
work: runs/sweeps/rates
run: {eval_every: 10000, eval_episodes: 10}
slurm: {cpus: 1, time: "01:00:00"}
axes:
  robot: walker2d
  log: medium-replay
  element: [obs, act, rew]
  mode: random
  rate: [0.1, 0.2, 0.3, 0.4, 0.5]
  algo: [iql, riql, rcfd]
  steps: 20000
grids:
  - {seed: 0}
  - {seed: 1}
  - {seed: 2}
report:
  out: docs/results/sweeps
  title: "Corruption rates on walker2d (the paper's Figure 4)"
  description: >-
    The shipped walker2d medium-replay log (50,000 transitions), one element corrupted at random
    at the rate on the horizontal axis (scale 1.0, RIQL's protocol, corruption seed 0); 20,000
    gradient steps; normalised score of the final evaluation over 10 episodes, mean ± std over
    training seeds.
  tables:
    - {title: "Normalised score", rows: [element, rate], columns: algo, metric: final_normalized,
       order: {algo: [iql, riql, rcfd], element: [obs, act, rew]}}
  plots:
    - {file: rates-walker2d.png, title: "walker2d: score against the corruption rate", x: rate,
       panels: [element], series: algo}
