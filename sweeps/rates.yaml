# The paper's Figure 4: corruption rates 0.1 to 0.5 on walker2d's paper-size log, each element
# corrupted at random (scale 1.0, RIQL's protocol), IQL, RIQL and RCFD at 50,000 steps, one seed
# (a smaller budget than the tables, stated in the report).
#   rcfd sweep run sweeps/rates.yaml -j 2; rcfd sweep report sweeps/rates.yaml
name: rates
results: docs/results/sweeps/rates.jsonl
work: runs/sweeps/rates
run: {eval_every: 10000, eval_episodes: 10}
slurm: {cpus: 1, time: "01:00:00"}
axes:
  robot: walker2d
  log: replay-paper
  element: [obs, act, rew]
  mode: random
  rate: [0.1, 0.2, 0.3, 0.4, 0.5]
  algo: [iql, riql, rcfd]
  seed: 0
  steps: 50000
report:
  out: docs/results/sweeps
  title: "Corruption rates on walker2d (the paper's Figure 4)"
  description: >-
    walker2d's paper-size SAC replay log (100,930 transitions), one element corrupted at random at
    the rate on the horizontal axis (scale 1.0, RIQL's protocol, corruption seed 0); 50,000
    gradient steps, seed 0; normalised score of the final evaluation over 10 episodes.
  tables:
    - {title: "Normalised score", rows: [element, rate], columns: algo, metric: final_normalized,
       order: {algo: [iql, riql, rcfd], element: [obs, act, rew]}}
  plots:
    - {file: rates-walker2d.png, title: "walker2d: score against the corruption rate", x: rate,
       panels: [element], series: algo}
