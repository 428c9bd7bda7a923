# The paper's Figure 3: RCFD without disentanglement, without perturbation and without the GCAN,
# next to full RCFD and IQL, on the hopper log with 30 % of its observations corrupted at random
# (scale 1.0, RIQL's protocol), 100k gradient steps, three seeds.
#   rcfd sweep run sweeps/ablation.yaml        (stop any time; run again to continue)
#   rcfd sweep report sweeps/ablation.yaml     (docs/results/sweeps/ablation.md)
name: ablation
results: docs/results/sweeps/ablation.jsonl
work: runs/sweeps/ablation
run: {eval_every: 25000, eval_episodes: 10}
slurm: {cpus: 1, time: {default: "02:00:00", iql: "01:00:00"}}
variants:
  full: {}
  no_disentangle: {rcfd: {disentangle: false}}
  no_perturbation: {rcfd: {perturbation: false}}
  no_gcan: {rcfd: {gcan: false}}
  # IQL with standardised states, as every algorithm now trains (config/defaults.yaml); named so
  # that its runs are told apart from the earlier raw-state IQL runs in the results file
  standardised: {iql: {normalize_obs: true}}
  # the paper's one objective against the two stages, both at the current code (full's runs
  # are older; staged is full's configuration named anew, so that it runs again)
  joint: {rcfd: {schedule: joint}}
  staged: {rcfd: {schedule: staged}}
  # the joint schedule with the GCAN trained by L_consistency alone (its repair still feeds the
  # encoder): the joint runs' GCAN lost recall as the policy's losses reached it (observation F1
  # 0.93 at the first repair, 0.65 at the end)
  joint_stopped: {rcfd: {schedule: joint, joint_input_gradient: false}}
axes:
  robot: hopper
  log: medium-replay
  element: obs
  mode: random
  rate: 0.3
  scale: 1.0
  algo: rcfd
  steps: 100000
# seed by seed, so a grid stopped half-way holds every variant of its first seeds
grids:
  - {seed: 0, variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 0, algo: iql, variant: standardised}
  - {seed: 1, variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 1, algo: iql, variant: standardised}
  - {seed: 2, variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 2, algo: iql, variant: standardised}
  - {seed: 0, variant: [joint, staged]}
  - {seed: 1, variant: [joint, staged]}
  - {seed: 2, variant: [joint, staged]}
  - {seed: [0, 1, 2], variant: joint_stopped}
  # the paper's Figure 3 reports the mean "under random corruption": the same ablation on the logs
  # with corrupted actions and rewards
  - {seed: 0, element: [act, rew], variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 0, element: [act, rew], algo: iql, variant: standardised}
  - {seed: 1, element: [act, rew], variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 1, element: [act, rew], algo: iql, variant: standardised}
  - {seed: 2, element: [act, rew], variant: [full, no_disentangle, no_perturbation, no_gcan]}
  - {seed: 2, element: [act, rew], algo: iql, variant: standardised}
report:
  out: docs/results/sweeps
  title: "RCFD ablations (the paper's Figure 3)"
  description: >-
    Hopper medium-replay, 30 % of the observations corrupted at random (scale 1.0, RIQL's
    protocol, corruption seed 0); 100,000 gradient steps; evaluation every 25,000 steps over 10
    episodes; normalised score of the final evaluation (RCFD as served, with the runtime's repair).
    `variant` is the RCFD switch turned off; IQL is the reference without any robustness.
  tables:
    - title: Normalised score
      rows: [algo, variant]
      metric: final_normalized
      filter: {element: obs}
      order: {variant: [full, no_disentangle, no_perturbation, no_gcan, staged, joint]}
    - title: Normalised score on each corrupted element
      rows: [algo, variant]
      columns: element
      metric: final_normalized
      order: {variant: [full, no_disentangle, no_perturbation, no_gcan, staged, joint], element: [obs, act, rew]}
    - title: Observation detection of the offline repair
      rows: [algo, variant]
      metric: detection.observation.f1
      digits: 3
      filter: {element: obs}
      order: {variant: [full, no_disentangle, no_perturbation, no_gcan]}
    - title: Training speed (steps/s, one thread)
      rows: [algo, variant]
      metric: steps_per_s
      digits: 0
  # the verdict of Figure 3 over the three corrupted elements: full RCFD against each part removed
  # and against IQL (the cells are the elements; each one's seeds resampled)
  comparisons:
    - {title: "Figure 3: full RCFD against each part removed and against IQL, over obs, act and rew",
       method: full, against: [no_disentangle, no_perturbation, no_gcan, standardised], by: variant,
       cells: [element], filter: {element: [obs, act, rew]}}
    - {title: "The same over the mean of the last three evaluations", method: full,
       against: [no_disentangle, no_perturbation, no_gcan, standardised], by: variant,
       metric: eval_curve.tail.3, cells: [element], filter: {element: [obs, act, rew]}}
  plots:
    - {file: ablation-curves.png, title: "Figure 3: RCFD learning curves", panels: [robot, element], series: variant,
       panel_order: {element: [obs, act, rew]},
       filter: {algo: rcfd, variant: [full, no_disentangle, no_perturbation, no_gcan]},
       order: [full, no_disentangle, no_perturbation, no_gcan]}
    # the paper's Figure 3: the final score of each variant (mean and std over seeds), IQL on
    # standardised states beside them
    - {file: ablation-bars.png, title: "Figure 3: RCFD ablation (hopper, random corruption)",
       kind: bar, x: variant, xlabel: "", panels: [element], panel_order: {element: [obs, act, rew]},
       filter: {variant: [full, no_disentangle, no_perturbation, no_gcan, standardised]},
       order: [full, no_disentangle, no_perturbation, no_gcan, standardised],
       labels: {full: RCFD, no_disentangle: w/o disentanglement, no_perturbation: w/o perturbation,
                no_gcan: w/o GCAN, standardised: IQL}}
