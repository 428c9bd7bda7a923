# The GCAN as section 4.3 writes it, against the default: attention queries from the node features
# (q_i = W_Q x_i, rcfd.gcan_queries: features) and detection on the attention edges alone (the
# paper's delta_ij > tau, rcfd.gcan_detection: edges), on every robot's log with 30 % of its
# observations corrupted at random, under RIQL's protocol and the sensor-consistent one. The
# repair report is RCFD's data stage (GCAN training, calibration, repair); 10 policy steps only.
#   rcfd sweep run sweeps/gcan.yaml; rcfd sweep report sweeps/gcan.yaml
name: gcan
results: docs/results/sweeps/gcan.jsonl
work: runs/sweeps/gcan
run: {eval_every: 0, eval_episodes: 1}
slurm: {cpus: 1, time: "00:30:00"}
variants:
  default: {}
  features: {rcfd: {gcan_queries: features}}
  edges: {rcfd: {gcan_detection: edges}}
  features_edges: {rcfd: {gcan_queries: features, gcan_detection: edges}}
axes:
  robot: [hopper, walker2d, halfcheetah]
  element: obs
  protocol: [riql, sensor]
  algo: rcfd
  steps: 10
report:
  out: docs/results/sweeps
  title: "The GCAN of section 4.3 against the default"
  description: >-
    Medium-replay logs, 30 % of the observations corrupted at random (scale 1.0, corruption seed
    0); RCFD's default configuration but for the variant's keys; P / R / F1 of the offline
    repair's observation flags. `default`: queries from the nodes' learned identities, the GDN
    error score plus the attention-edge deviation; `features`: queries from the node features;
    `edges`: detection on the attention-edge deviation alone.
  tables:
    - {title: "Observation F1, RIQL protocol", rows: [robot], columns: variant, metric: detection.observation.f1,
       digits: 3, filter: {protocol: riql}, order: {variant: [default, features, edges, features_edges]}}
    - {title: "Observation F1, sensor protocol", rows: [robot], columns: variant, metric: detection.observation.f1,
       digits: 3, filter: {protocol: sensor}, order: {variant: [default, features, edges, features_edges]}}
    - {title: "Observation precision, RIQL protocol", rows: [robot], columns: variant,
       metric: detection.observation.precision, digits: 3, filter: {protocol: riql},
       order: {variant: [default, features, edges, features_edges]}}
    - {title: "Observation recall, RIQL protocol", rows: [robot], columns: variant,
       metric: detection.observation.recall, digits: 3, filter: {protocol: riql},
       order: {variant: [default, features, edges, features_edges]}}
