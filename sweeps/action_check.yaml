# Does the inverse-dynamics action check (docs/rcfd.md#the-inverse-dynamics-action-check-offline-only)
# find corrupted actions without the duplicate copies of each state? The GCAN's own action
# diagnosis (the default) against the check judging the actions of every transition whose two
# states the GCAN flags in no channel (action_check_without_duplicates), on every robot's
# medium-replay log with its actions, observations or rewards corrupted at random (RIQL's
# protocol, and observations under the sensor-consistent protocol too): the action F1 on the
# action logs, and the clean actions each flags on the others.
# The repair report is RCFD's data stage (GCAN training, calibration, repair of the whole log);
# 10 policy steps only.
#   rcfd sweep run sweeps/action_check.yaml; rcfd sweep report sweeps/action_check.yaml
name: action_check
results: docs/results/sweeps/action_check.jsonl
work: runs/sweeps/action_check
run: {eval_every: 0, eval_episodes: 1}
slurm: {cpus: 1, time: "00:30:00"}
variants:
  # explicit, so that a change of the defaults does not change what a variant means
  gcan: {rcfd: {action_check_without_duplicates: false}}
  quadratic: {rcfd: {action_check_without_duplicates: true, action_check_model: quadratic}}
  network: {rcfd: {action_check_without_duplicates: true, action_check_model: mlp}}
axes:
  robot: [hopper, walker2d, halfcheetah]
  element: [act, obs, rew]
  algo: rcfd
  steps: 10
grids:
  - {}
  # a faulty sensor's log: states the GCAN misses make clean actions look wrong to the check
  - {element: obs, protocol: sensor}
report:
  out: docs/results/sweeps
  title: "The action check without duplicates"
  description: >-
    Medium-replay logs, 30 % of one element corrupted at random (scale 1.0, RIQL's protocol,
    corruption seed 0); RCFD's default configuration (no duplicate copies used anywhere) but for
    the variant: `gcan`, the GCAN judges every action; `quadratic` and `network`, the
    inverse-dynamics check (least squares on quadratic features, or the cross-fitted networks
    with a Laplace head) judges the actions of the transitions whose states the GCAN does not
    flag, where the check was chosen over the GCAN on held-out data. P / R / F1 of the offline repair's action flags.
  tables:
    - {title: "Action F1 on the action logs", rows: [robot], columns: variant, metric: detection.action.f1,
       digits: 3, filter: {element: act}, order: {variant: [gcan, quadratic, network]}}
    - {title: "Action precision on the action logs", rows: [robot], columns: variant,
       metric: detection.action.precision, digits: 3, filter: {element: act}, order: {variant: [gcan, quadratic, network]}}
    - {title: "Action recall on the action logs", rows: [robot], columns: variant, metric: detection.action.recall,
       digits: 3, filter: {element: act}, order: {variant: [gcan, quadratic, network]}}
    - {title: "Action repair RMSE after (before in the next table)", rows: [robot], columns: variant,
       metric: detection.action.repair_rmse_after, digits: 3, filter: {element: act}, order: {variant: [gcan, quadratic, network]}}
    - {title: "Action repair RMSE before", rows: [robot], columns: variant,
       metric: detection.action.repair_rmse_before, digits: 3, filter: {element: act}, order: {variant: [gcan, quadratic, network]}}
    - {title: "Clean actions flagged on the observation and reward logs (of 50,000)", rows: [robot, element],
       columns: variant, metric: detection.action.flagged, digits: 0, filter: {element: [obs, rew], protocol: riql},
       order: {variant: [gcan, quadratic, network], element: [obs, rew]}}
    - {title: "Clean actions flagged on the sensor-protocol observation logs (of 50,000)", rows: [robot],
       columns: variant, metric: detection.action.flagged, digits: 0, filter: {element: obs, protocol: sensor},
       order: {variant: [gcan, quadratic, network]}}
    - {title: "Observation F1 (unchanged by the check)", rows: [robot, protocol], columns: variant,
       metric: detection.observation.f1, digits: 3, filter: {element: obs}, order: {variant: [gcan, quadratic, network]}}
