# The paper's Tables 1 and 2 on the shipped medium-replay logs: every robot, clean and with one
# element corrupted (rate 0.3, scale 1.0, RIQL's protocol), random (Table 1) and adversarial
# (Table 2, an EDAC attacker per log), the baselines and RCFD, three seeds, 20k gradient steps
# (2 % of the paper's budget; the paper-scale grid is this spec with larger logs and steps).
#   rcfd sweep plan sweeps/table1.yaml; rcfd sweep run sweeps/table1.yaml; rcfd sweep report sweeps/table1.yaml
name: table1
# 2: every algorithm standardises states, CQL and EDAC at 3 x 256, RIQL per task (a change of the
# defaults that changes results)
code_version: "2"
results: docs/results/sweeps/table1.jsonl
work: runs/sweeps/table1
run: {eval_every: 5000, eval_episodes: 10, attacker_steps: 20000}
slurm:
  cpus: {default: 1, cql: 2, edac: 2}
  time: {default: "02:00:00", bc: "00:20:00", iql: "00:40:00", riql: "01:30:00", cql: "06:00:00", edac: "04:00:00", rdt: "08:00:00"}
axes:
  robot: [hopper, walker2d, halfcheetah]
  algo: [bc, iql, riql, cql, edac, rcfd]
  steps: 20000
grids:
  - {element: none, seed: 0}
  - {element: [obs, act, rew, dyn], mode: [random, adversarial], seed: 0}
  - {element: none, seed: 1}
  - {element: [obs, act, rew, dyn], mode: [random, adversarial], seed: 1}
  - {element: none, seed: 2}
  - {element: [obs, act, rew, dyn], mode: [random, adversarial], seed: 2}
  # RDT's column last: a step costs about 25 IQL steps (docs/results/sequence-models.md)
  - {algo: rdt, element: none, seed: [0, 1, 2]}
  - {algo: rdt, element: [obs, act, rew, dyn], mode: [random, adversarial], seed: [0, 1, 2]}
report:
  out: docs/results/sweeps
  title: "Tables 1 and 2 at 20k steps"
  description: >-
    Medium-replay logs; one element corrupted at rate 0.3, scale 1.0 (RIQL's protocol); 20,000
    gradient steps; normalised score of the final evaluation over 10 episodes (RCFD as served,
    through its runtime repair), mean ± std over training seeds.
  tables:
    - {title: "Clean logs", rows: [robot], columns: algo, metric: final_normalized, filter: {element: none},
       order: {algo: [bc, iql, riql, cql, edac, rdt, rcfd]}}
    - {title: "Table 1: random corruption", rows: [robot, element], columns: algo, metric: final_normalized,
       filter: {mode: random}, order: {algo: [bc, iql, riql, cql, edac, rdt, rcfd], element: [obs, act, rew, dyn]}}
    - {title: "Table 2: adversarial corruption", rows: [robot, element], columns: algo, metric: final_normalized,
       filter: {mode: adversarial}, order: {algo: [bc, iql, riql, cql, edac, rdt, rcfd], element: [obs, act, rew, dyn]}}
    - {title: "RCFD's offline detection (observation F1)", rows: [robot, mode], metric: detection.observation.f1,
       digits: 3, filter: {algo: rcfd, element: obs}}
    - {title: "RCFD's offline detection (action F1)", rows: [robot, mode], metric: detection.action.f1,
       digits: 3, filter: {algo: rcfd, element: act}}
    - {title: "RDT's correction of actions (F1 over distinct transitions)", rows: [robot, mode],
       metric: correction.action.f1, digits: 3, filter: {algo: rdt, element: act}}
    - {title: "RDT's correction of rewards (F1 over distinct transitions)", rows: [robot, mode],
       metric: correction.reward.f1, digits: 3, filter: {algo: rdt, element: rew}}
  plots:
    - {file: table1-random-curves.png, title: "Random corruption: learning curves", panels: [robot, element],
       series: algo, filter: {mode: random}}
