# The paper's Figure 5: each of lambda_cause, lambda_contrastive and lambda_consistency over
# {0, 0.3, 0.5, 0.7, 1.0} with the other two at Table A2's values (0.5, 0.5, 0.7), RCFD trained
# with the joint objective (rcfd.schedule: joint, where lambda_consistency weighs the GCAN against
# the rest of J); the default point also with the staged schedule. Hopper, 30 % of observations
# corrupted at random, 10k gradient steps.
#   rcfd sweep run sweeps/lambda.yaml; rcfd sweep report sweeps/lambda.yaml
name: lambda
results: docs/results/sweeps/lambda.jsonl
work: runs/sweeps/lambda
run: {eval_every: 0, eval_episodes: 10}
slurm: {cpus: 1, time: "00:30:00"}
variants:
  joint: {rcfd: {schedule: joint}}
  staged: {rcfd: {schedule: staged}}
  cause_0: {rcfd: {schedule: joint, lambda_cause: 0.0}}
  cause_0.3: {rcfd: {schedule: joint, lambda_cause: 0.3}}
  cause_0.7: {rcfd: {schedule: joint, lambda_cause: 0.7}}
  cause_1.0: {rcfd: {schedule: joint, lambda_cause: 1.0}}
  contrastive_0: {rcfd: {schedule: joint, lambda_contrastive: 0.0}}
  contrastive_0.3: {rcfd: {schedule: joint, lambda_contrastive: 0.3}}
  contrastive_0.7: {rcfd: {schedule: joint, lambda_contrastive: 0.7}}
  contrastive_1.0: {rcfd: {schedule: joint, lambda_contrastive: 1.0}}
  consistency_0: {rcfd: {schedule: joint, lambda_consistency: 0.0}}
  consistency_0.3: {rcfd: {schedule: joint, lambda_consistency: 0.3}}
  consistency_0.5: {rcfd: {schedule: joint, lambda_consistency: 0.5}}
  consistency_1.0: {rcfd: {schedule: joint, lambda_consistency: 1.0}}
axes:
  robot: hopper
  element: obs
  algo: rcfd
  steps: 10000
grids:
  - {seed: 0}
  - {seed: 1}
  - {seed: 2}
  # the paper's Figure 5 covers "all corruption scenarios": the same weights on the logs with
  # corrupted actions and rewards
  - {seed: 0, element: [act, rew]}
  - {seed: 1, element: [act, rew]}
  - {seed: 2, element: [act, rew]}
report:
  out: docs/results/sweeps
  title: "Loss weights (the paper's Figure 5), joint objective"
  description: >-
    Hopper medium-replay, 30 % of the observations corrupted at random (scale 1.0, RIQL's
    protocol); 10,000 gradient steps; 10 evaluation episodes at the end. `joint` is Table A2's
    point (0.5, 0.5, 0.7); each other variant changes one weight. Detection is the observation F1
    of the last repair of the log by the GCAN trained inside J.
  tables:
    - title: Normalised score, random observation corruption
      rows: [variant]
      columns: seed
      metric: final_normalized
      filter: {element: obs}
    - title: Normalised score over seeds
      rows: [variant]
      columns: element
      metric: final_normalized
      order: {element: [obs, act, rew]}
    - title: Observation F1 of the GCAN's last repair
      rows: [variant]
      metric: detection.observation.f1
      digits: 3
      filter: {element: obs}
  plots:
    # the paper's Figure 5: the score against each weight, the others at Table A2's values (the
    # variant joint is that point in every panel)
    - file: lambda.png
      title: "Figure 5: loss weights, hopper, random corruption (joint objective)"
      x: variant
      panels: [element]
      xlabel: "weight"
      x_values:
        "(a) lambda_contrastive": {contrastive_0: 0, contrastive_0.3: 0.3, joint: 0.5, contrastive_0.7: 0.7, contrastive_1.0: 1.0}
        "(b) lambda_consistency": {consistency_0: 0, consistency_0.3: 0.3, consistency_0.5: 0.5, joint: 0.7, consistency_1.0: 1.0}
        "(c) lambda_cause": {cause_0: 0, cause_0.3: 0.3, joint: 0.5, cause_0.7: 0.7, cause_1.0: 1.0}
