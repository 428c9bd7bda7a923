# GCAN detection without duplicate copies on every robot: random corruption at rate 0.3, scale
# 1.0, of observations (RIQL's protocol and the sensor-consistent one), actions and rewards. The
# repair report comes from RCFD's data stage (GCAN training, calibration, repair of the whole log);
# 10 policy steps only, since the policy is not what is measured. The variant `twins` turns on the
# duplicate-state check (off by default; a faulty sensor leaves no clean twin), reported beside.
# code_version 2: the runs at the current action check (cross-fitted networks); the first ones
# (least squares) stay in the results file.
#   rcfd sweep run sweeps/detection.yaml; rcfd sweep report sweeps/detection.yaml
name: detection
code_version: "2"
results: docs/results/sweeps/detection.jsonl
work: runs/sweeps/detection
run: {eval_every: 0, eval_episodes: 1}
slurm: {cpus: 1, time: "00:30:00"}
variants:
  default: {}
  twins: {rcfd: {duplicates: true}}
  # the paper's KL(A || A0) on the GCAN's attention-refined edges (gcan_lambda_kl; off by default),
  # with kl0 the default configuration again, run at the same commit as the others
  kl0: {rcfd: {gcan_lambda_kl: 0.0}}
  kl001: {rcfd: {gcan_lambda_kl: 0.01}}
  kl01: {rcfd: {gcan_lambda_kl: 0.1}}
  kl1: {rcfd: {gcan_lambda_kl: 1.0}}
axes:
  robot: [hopper, walker2d, halfcheetah]
  algo: rcfd
  steps: 10
grids:
  - {variant: default, element: obs, protocol: [riql, sensor]}
  - {variant: default, element: [act, rew]}
  - {variant: twins, element: obs, protocol: [riql, sensor]}
  - {variant: twins, element: [act, rew]}
  - {variant: [kl0, kl001, kl01, kl1], element: obs, protocol: [riql, sensor]}
report:
  out: docs/results/sweeps
  title: "Detection without twins, every robot"
  description: >-
    Medium-replay logs, 30 % of one element corrupted at random (scale 1.0, corruption seed 0);
    the default RCFD configuration (no duplicate-copy information anywhere), and beside it the
    same with the duplicate-state check on (variant twins); P / R / F1 of the offline repair's
    flags against the log's CorruptionRecords.
  tables:
    - {title: Observation F1, rows: [robot, variant], columns: protocol, metric: detection.observation.f1, digits: 3,
       filter: {element: obs}}
    - {title: Observation precision, rows: [robot, variant], columns: protocol, metric: detection.observation.precision,
       digits: 3, filter: {element: obs}}
    - {title: Observation recall, rows: [robot, variant], columns: protocol, metric: detection.observation.recall,
       digits: 3, filter: {element: obs}}
    - {title: "Observation RMSE to the truth before repair (std units)", rows: [robot, variant], columns: protocol,
       metric: detection.observation.repair_rmse_before, digits: 3, filter: {element: obs}}
    - {title: "Observation RMSE to the truth after repair (std units)", rows: [robot, variant], columns: protocol,
       metric: detection.observation.repair_rmse_after, digits: 3, filter: {element: obs}}
    - {title: Action F1, rows: [robot], columns: variant, metric: detection.action.f1, digits: 3, filter: {element: act}}
    - {title: Action precision, rows: [robot], columns: variant, metric: detection.action.precision, digits: 3,
       filter: {element: act}}
    - {title: Action recall, rows: [robot], columns: variant, metric: detection.action.recall, digits: 3,
       filter: {element: act}}
    - {title: "Action RMSE to the truth before repair (std units)", rows: [robot], columns: variant,
       metric: detection.action.repair_rmse_before, digits: 3, filter: {element: act}}
    - {title: "Action RMSE to the truth after repair (std units)", rows: [robot], columns: variant,
       metric: detection.action.repair_rmse_after, digits: 3, filter: {element: act}}
    - {title: Reward F1, rows: [robot], columns: variant, metric: detection.reward.f1, digits: 3, filter: {element: rew}}
    - {title: Reward precision, rows: [robot], columns: variant, metric: detection.reward.precision, digits: 3,
       filter: {element: rew}}
    - {title: Reward recall, rows: [robot], columns: variant, metric: detection.reward.recall, digits: 3,
       filter: {element: rew}}
    - {title: "Reward RMSE to the truth before repair", rows: [robot], columns: variant,
       metric: detection.reward.repair_rmse_before, digits: 3, filter: {element: rew}}
    - {title: "Reward RMSE to the truth after repair", rows: [robot], columns: variant,
       metric: detection.reward.repair_rmse_after, digits: 3, filter: {element: rew}}
