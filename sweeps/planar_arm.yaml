# The fourth robot (docs/robot_spec.md): IQL and RCFD on the planar arm's full-replay log, clean and
# with 30 % of its observations or actions corrupted at random (scale 1.0, RIQL's protocol), 10k
# gradient steps, three seeds.
#   rcfd sweep run sweeps/planar_arm.yaml; rcfd sweep report sweeps/planar_arm.yaml
name: planar_arm
# 2: every algorithm standardises states, CQL and EDAC at 3 x 256, RIQL per task (a change of the
# defaults that changes results)
code_version: "2"
results: docs/results/sweeps/planar_arm.jsonl
work: runs/sweeps/planar_arm
run: {eval_every: 5000, eval_episodes: 10}
slurm: {cpus: 1, time: {default: "00:30:00"}}
axes:
  robot: planar_arm
  log: full-replay
  algo: [iql, rcfd]
  steps: 10000
grids:
  - {element: none, seed: 0}
  - {element: [obs, act], mode: random, rate: 0.3, scale: 1.0, seed: 0}
  - {element: none, seed: 1}
  - {element: [obs, act], mode: random, rate: 0.3, scale: 1.0, seed: 1}
  - {element: none, seed: 2}
  - {element: [obs, act], mode: random, rate: 0.3, scale: 1.0, seed: 2}
report:
  out: docs/results/sweeps
  title: "The planar arm (a robot of one's own) at 10k steps"
  description: >-
    The planar arm's full-replay log (SAC, 30,000 transitions, bags/planar_arm-full-replay.bag);
    clean, or one element corrupted at rate 0.3, scale 1.0 (RIQL's protocol); 10,000 gradient
    steps; normalised score of the final evaluation over 10 episodes (reference scores of the
    spec: random -663.91, expert -8.02; RCFD as served, through its runtime repair), mean ± std
    over training seeds.
  tables:
    - {title: "Normalised score", rows: [element], columns: algo, metric: final_normalized,
       order: {algo: [iql, rcfd], element: [none, obs, act]}}
    - {title: "RCFD's offline detection (observation F1)", rows: [element], metric: detection.observation.f1,
       digits: 3, filter: {algo: rcfd, element: obs}}
