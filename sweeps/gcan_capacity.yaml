# Is the GCAN's detection short of 0.9 on walker2d and halfcheetah because the network underfits
# their dynamics? The default GCAN against longer training, a wider network, both (16,000, 32,000
# and 64,000 steps; node embedding 64 / output MLP 128, and 128 / 256), and a longer
# window of past values per node, on every robot's log with 30 % of its observations corrupted at
# random (RIQL's protocol and the sensor-consistent one). The repair report is RCFD's data stage
# (GCAN training, calibration, repair of the whole log); 10 policy steps only.
#   rcfd sweep run sweeps/gcan_capacity.yaml; rcfd sweep report sweeps/gcan_capacity.yaml
name: gcan_capacity
results: docs/results/sweeps/gcan_capacity.jsonl
work: runs/sweeps/gcan_capacity
run: {eval_every: 0, eval_episodes: 1}
slurm: {cpus: 1, time: "00:30:00"}
variants:
  default: {}
  steps16k: {rcfd: {gcan_steps: 16000}}
  wide: {rcfd: {gcan_embed: 64, gcan_hidden: 128}}
  steps16k_wide: {rcfd: {gcan_steps: 16000, gcan_embed: 64, gcan_hidden: 128}}
  window5: {rcfd: {gcan_window: 5}}
  steps32k: {rcfd: {gcan_steps: 32000}}
  steps32k_wide: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128}}
  steps64k_wide: {rcfd: {gcan_steps: 64000, gcan_embed: 64, gcan_hidden: 128}}
  steps32k_wider: {rcfd: {gcan_steps: 32000, gcan_embed: 128, gcan_hidden: 256}}
  # which of the two widths the sensor protocol needs (the 128 / 256 network costs the runtime
  # about ten times the default's step)
  steps32k_embed128: {rcfd: {gcan_steps: 32000, gcan_embed: 128}}
  steps32k_hidden256: {rcfd: {gcan_steps: 32000, gcan_hidden: 256}}
  # under the sensor protocol 30 % of the training targets are corrupted: a larger trim with the
  # wide network (the larger networks did worse on halfcheetah)
  steps32k_wide_trim40: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, gcan_trim: 0.4}}
  steps32k_wider_trim40: {rcfd: {gcan_steps: 32000, gcan_embed: 128, gcan_hidden: 256, gcan_trim: 0.4}}
  # recall is what the sensor protocol lacks (precision 0.95): a higher target false-alarm rate
  # for the calibrated threshold (default 0.02)
  steps32k_wide_trim40_fa04: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, gcan_trim: 0.4, gcan_false_alarm: 0.04}}
  steps32k_wide_trim40_fa08: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, gcan_trim: 0.4, gcan_false_alarm: 0.08}}
  steps32k_wide_trim40_fa12: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, gcan_trim: 0.4, gcan_false_alarm: 0.12}}
  steps32k_wide_trim40_fa16: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, gcan_trim: 0.4, gcan_false_alarm: 0.16}}
  # what a sender node embeds: the paper's X = W_e [s, a, r] + b read literally (the whole
  # transition) against the per-channel form, both at the same code (channel is the default named
  # anew, so that it runs beside transition)
  nodes_channel: {rcfd: {gcan_nodes: channel}}
  nodes_transition: {rcfd: {gcan_nodes: transition}}
axes:
  robot: [hopper, walker2d, halfcheetah]
  element: obs
  protocol: [riql, sensor]
  algo: rcfd
  steps: 10
grids:
  - {variant: [default, steps16k, wide, steps16k_wide, window5, steps32k, steps32k_wide, steps64k_wide, steps32k_wider]}
  - {variant: [steps32k_embed128, steps32k_hidden256], robot: [walker2d, halfcheetah], protocol: sensor}
  - {variant: steps32k_wide_trim40, robot: [walker2d, halfcheetah], protocol: sensor}
  - {variant: steps32k_wider_trim40, robot: [halfcheetah, walker2d, hopper], protocol: sensor}
  - {variant: [steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08], robot: [halfcheetah, walker2d, hopper], protocol: sensor}
  - {variant: [steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16], robot: halfcheetah, protocol: sensor}
  - {variant: steps32k_wide_trim40_fa12, robot: [walker2d, hopper], protocol: sensor}
  # the sensor protocol's best single setting under RIQL's protocol too: one setting for all six cells?
  - {variant: steps32k_wide_trim40_fa12, robot: [hopper, walker2d, halfcheetah], protocol: riql}
  # it is not (RIQL's protocol: precision 0.58 on hopper): the lower false-alarm targets there
  - {variant: [steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40], robot: [hopper, walker2d, halfcheetah], protocol: riql}
  - {variant: [nodes_transition, nodes_channel]}
  - {variant: [nodes_transition, nodes_channel], seed: [1, 2]}
report:
  out: docs/results/sweeps
  title: "The GCAN's capacity and detection"
  description: >-
    Medium-replay logs, 30 % of the observations corrupted at random (scale 1.0, corruption seed
    0); RCFD's default configuration but for the variant's keys (default: 4,000 GCAN steps, node
    embedding 32, output MLP 64, window 3); P / R / F1 of the offline repair's observation flags.
  tables:
    - {title: "Observation F1, RIQL protocol", rows: [robot], columns: variant, metric: detection.observation.f1,
       digits: 3, filter: {protocol: riql}, order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
    - {title: "Observation F1, sensor protocol", rows: [robot], columns: variant, metric: detection.observation.f1,
       digits: 3, filter: {protocol: sensor}, order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
    - {title: "Observation precision, RIQL protocol", rows: [robot], columns: variant,
       metric: detection.observation.precision, digits: 3, filter: {protocol: riql},
       order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
    - {title: "Observation recall, RIQL protocol", rows: [robot], columns: variant,
       metric: detection.observation.recall, digits: 3, filter: {protocol: riql},
       order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
    - {title: "Observation precision, sensor protocol", rows: [robot], columns: variant,
       metric: detection.observation.precision, digits: 3, filter: {protocol: sensor},
       order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
    - {title: "Observation recall, sensor protocol", rows: [robot], columns: variant,
       metric: detection.observation.recall, digits: 3, filter: {protocol: sensor},
       order: {variant: [default, steps16k, steps32k, wide, steps16k_wide, steps32k_wide, steps64k_wide, steps32k_wider, steps32k_embed128, steps32k_hidden256, steps32k_wide_trim40, steps32k_wide_trim40_fa04, steps32k_wide_trim40_fa08, steps32k_wide_trim40_fa12, steps32k_wide_trim40_fa16, steps32k_wider_trim40, window5, nodes_channel, nodes_transition]}}
