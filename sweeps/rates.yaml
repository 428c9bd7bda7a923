# The paper's Figure 4: corruption rates 0.1 to 0.5 on walker2d, each element corrupted at random
# (scale 1.0, RIQL's protocol, corruption seed 0), IQL, RIQL and RCFD at 20,000 steps, seeds 0-2
# in turn (a smaller budget than the tables, stated in the report), on walker2d's paper-size log
# (bags/walker2d-replay-paper.bag, 200,000 transitions); RCFD with the GCAN setting of its cells in
# sweeps/paper.yaml.
#   rcfd sweep run sweeps/rates.yaml -j 2; rcfd sweep report sweeps/rates.yaml
name: rates
results: docs/results/sweeps/rates.jsonl
work: runs/sweeps/rates
run: {eval_every: 10000, eval_episodes: 10}
slurm: {cpus: 1, time: "01:00:00"}
variants:
  gcan32k_wide: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, action_check_model: mlp}}
axes:
  robot: walker2d
  log: replay-paper
  element: [obs, act, rew]
  mode: random
  rate: [0.1, 0.2, 0.3, 0.4, 0.5]
  steps: 20000
grids:
  - {algo: [iql, riql], variant: default, seed: 0}
  - {algo: rcfd, variant: gcan32k_wide, seed: 0}
  - {algo: [iql, riql], variant: default, seed: 1}
  - {algo: rcfd, variant: gcan32k_wide, seed: 1}
  - {algo: [iql, riql], variant: default, seed: 2}
  - {algo: rcfd, variant: gcan32k_wide, seed: 2}
report:
  out: docs/results/sweeps
  title: "Corruption rates on walker2d (the paper's Figure 4)"
  description: >-
    walker2d's paper-size SAC replay log (200,000 transitions), one element corrupted at random
    at the rate on the horizontal axis (scale 1.0, RIQL's protocol, corruption seed 0); 20,000
    gradient steps; normalised score of the final evaluation over 10 episodes, mean ± std over
    training seeds.
  tables:
    - {title: "Normalised score", rows: [element, rate], columns: algo, metric: final_normalized,
       order: {algo: [iql, riql, rcfd], element: [obs, act, rew]}}
  plots:
    - {file: rates-walker2d.png, title: "walker2d: score against the corruption rate", x: rate,
       panels: [element], series: algo}
