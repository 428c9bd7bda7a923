# The paper's evaluation (Tables 1 and 2, and a table of simultaneous corruption) on the
# paper-size logs (bags/<robot>-replay-paper.bag: the sample counts of the paper's Table A1).
# IQL, RIQL and RCFD at 100,000 gradient steps, three seeds, every cell; CQL and RDT, whose steps
# cost 20 to 30 times IQL's here, at 20,000 (the largest budget the plan affords them: see
# docs/results/paper.md). One element corrupted at rate 0.3, scale 1.0 (RIQL's protocol; the
# corruption seed 0, apart from the training seed), random or adversarial (RIQL's EDAC attacker,
# 20,000 steps); the simultaneous table corrupts all four elements on independent index sets.
# Grids run seed by seed, IQL, RIQL and RCFD first, so a stopped grid holds whole tables.
#   rcfd sweep run sweeps/paper.yaml -j 2; rcfd sweep report sweeps/paper.yaml
name: paper
results: docs/results/sweeps/paper.jsonl
work: runs/sweeps/paper
run: {eval_every: 10000, eval_episodes: 10, attacker_steps: 20000}
variants:
  # RCFD's action check as the network of docs/rcfd.md, named so that RCFD's runs made with the
  # earlier least-squares check (results kept in the jsonl, no longer planned) are not mistaken
  # for them; IQL's and RIQL's runs do not use it and keep their ids
  netcheck: {rcfd: {action_check_model: mlp}}
  gcan32k_wide: {rcfd: {gcan_steps: 32000, gcan_embed: 64, gcan_hidden: 128, action_check_model: mlp}}
  # the paper's one objective J (schedule joint): on the hopper random-observation log at 100k
  # steps it scored 36.4 +- 3.6 over three seeds against the staged schedule's 24.5 +- 25.5
  # (sweeps/ablation.yaml), so its column starts on hopper
  joint_netcheck: {rcfd: {schedule: joint, action_check_model: mlp}}
  # the same with the GCAN trained by L_consistency alone (joint_input_gradient: false): on the
  # hopper medium-replay log the joint GCAN's observation F1 fell from 0.93 to 0.65 as the
  # encoder's losses reached it, and stayed at 0.92 with that path stopped (sweeps/ablation.yaml)
  joint_stopped_netcheck: {rcfd: {schedule: joint, joint_input_gradient: false, action_check_model: mlp}}
slurm:
  cpus: 1
  time: {default: "01:00:00", cql: "03:00:00", rdt: "03:00:00"}
axes:
  # walker2d's log has 200,000 transitions, not the paper's 100,930: its SAC reached the medium
  # target only then (bags/README.md)
  robot: [hopper, halfcheetah, walker2d]
  log: replay-paper
  corruption_seed: 0
grids:
  # RCFD's GCAN on halfcheetah and walker2d: 32,000 training steps, node embedding 64, output MLP
  # 128, the best setting of sweeps/gcan_capacity.yaml on halfcheetah (observation F1 0.775 ->
  # 0.924 under RIQL's protocol on the medium-replay log) and within 0.014 of walker2d's best
  # (0.895 against 0.909 at 32k steps narrow; 0.858 with the default); hopper keeps the default,
  # which was its best (0.936)
  - {algo: [iql, riql], variant: default, element: none, steps: 100000, seed: 0}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: none, steps: 100000, seed: 0}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: none, steps: 100000, seed: 0}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: none, steps: 100000, seed: 0}
  - {algo: [iql, riql], variant: default, element: [obs, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: [obs, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: [iql, riql], variant: default, element: none, steps: 100000, seed: 1}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: none, steps: 100000, seed: 1}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: none, steps: 100000, seed: 1}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: none, steps: 100000, seed: 1}
  - {algo: [iql, riql], variant: default, element: [obs, act, rew], mode: random, steps: 100000, seed: 1}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: [obs, act, rew], mode: random, steps: 100000, seed: 1}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 1}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 1}
  - {algo: rcfd, robot: hopper, variant: joint_netcheck, element: none, steps: 100000, seed: 0}
  - {algo: rcfd, robot: hopper, variant: joint_netcheck, element: [obs, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: rcfd, robot: hopper, variant: joint_stopped_netcheck, element: [obs, none, act, rew], mode: random, steps: 100000, seed: 0}
  - {algo: [iql, riql], variant: default, element: none, steps: 100000, seed: 2}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: none, steps: 100000, seed: 2}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: none, steps: 100000, seed: 2}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: none, steps: 100000, seed: 2}
  - {algo: [iql, riql], variant: default, element: [obs, act, rew], mode: random, steps: 100000, seed: 2}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: [obs, act, rew], mode: random, steps: 100000, seed: 2}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 2}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: [obs, act, rew], mode: random, steps: 100000, seed: 2}
  - {algo: [iql, riql], variant: default, element: [obs, act, rew], mode: adversarial, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: [obs, act, rew], mode: adversarial, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: [obs, act, rew], mode: adversarial, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: [obs, act, rew], mode: adversarial, steps: 100000, seed: [0, 1, 2]}
  - {algo: [iql, riql], variant: default, element: "obs,act,rew,dyn", mode: random, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: hopper, variant: netcheck, element: "obs,act,rew,dyn", mode: random, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: halfcheetah, variant: gcan32k_wide, element: "obs,act,rew,dyn", mode: random, steps: 100000, seed: [0, 1, 2]}
  - {algo: rcfd, robot: walker2d, variant: gcan32k_wide, element: "obs,act,rew,dyn", mode: random, steps: 100000, seed: [0, 1, 2]}
  - {algo: [cql, rdt], variant: default, element: none, steps: 20000, seed: 0}
  - {algo: [cql, rdt], variant: default, element: [obs, act, rew], mode: [random, adversarial], steps: 20000, seed: 0}
  - {algo: [cql, rdt], variant: default, element: none, steps: 20000, seed: [1, 2]}
  - {algo: [cql, rdt], variant: default, element: [obs, act, rew], mode: [random, adversarial], steps: 20000, seed: [1, 2]}
report:
  out: docs/results/sweeps
  title: "The paper's Tables 1 and 2 on the paper-size logs"
  description: >-
    SAC replay logs of the paper's sizes (hopper 200,920 and halfcheetah 101,000 transitions;
    walker2d 200,000, twice the paper's, where its SAC reached the medium target); one element corrupted at rate 0.3, scale 1.0 (RIQL's protocol), or all four at
    once; IQL, RIQL and RCFD trained 100,000 gradient steps, CQL and RDT 20,000; normalised score
    of the final evaluation over 10 episodes (RCFD as served, through its runtime repair), mean ±
    std over training seeds. Every algorithm sees standardised states; RIQL uses its per-task
    table.
  tables:
    - {title: "Clean logs", rows: [robot], columns: algo, metric: final_normalized, filter: {element: none, variant: [default, netcheck, gcan32k_wide]},
       order: {algo: [cql, iql, riql, rdt, rcfd], robot: [halfcheetah, walker2d, hopper]}}
    - {title: "Table 1: random corruption", rows: [robot, element], columns: algo, metric: final_normalized,
       filter: {mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]},
       order: {algo: [cql, iql, riql, rdt, rcfd], robot: [halfcheetah, walker2d, hopper], element: [obs, act, rew]}}
    - {title: "RCFD with the paper's one objective (schedule joint) beside the staged one, hopper", rows: [element, mode],
       columns: variant, metric: final_normalized, filter: {algo: rcfd, robot: hopper, variant: [netcheck, joint_netcheck, joint_stopped_netcheck]},
       order: {variant: [netcheck, joint_netcheck, joint_stopped_netcheck], element: [none, obs, act, rew]}}
    - {title: "Table 1, the mean of the last three evaluations (80k, 90k and 100k steps)", rows: [robot, element],
       columns: algo, metric: eval_curve.tail.3, filter: {algo: [iql, riql, rcfd], mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]},
       order: {algo: [iql, riql, rcfd], robot: [halfcheetah, walker2d, hopper], element: [obs, act, rew]},
       note: "A single final evaluation of 10 episodes moves by tens of points between neighbouring evaluations on walker2d; the mean of the last three is the steadier reading of the same runs. A run resumed late by an earlier binary, whose curve starts at its resume, has fewer than three points and is left out here: hence the cells with fewer seeds than in Table 1. CQL and RDT train 20,000 steps (two evaluations) and have no such column."}
    - {title: "Table 2: adversarial corruption", rows: [robot, element], columns: algo, metric: final_normalized,
       filter: {mode: adversarial, variant: [default, netcheck, gcan32k_wide]}, order: {algo: [cql, iql, riql, rdt, rcfd], robot: [halfcheetah, walker2d, hopper],
       element: [obs, act, rew]}}
    - {title: "All four elements corrupted at once (rate 0.3 each)", rows: [robot], columns: algo,
       metric: final_normalized, filter: {element: "obs,act,rew,dyn", variant: [default, netcheck, gcan32k_wide]},
       order: {algo: [iql, riql, rcfd], robot: [halfcheetah, walker2d, hopper]}}
    - {title: "RCFD's offline detection (observation F1)", rows: [robot, mode], metric: detection.observation.f1,
       digits: 3, filter: {algo: rcfd, element: obs, variant: [default, netcheck, gcan32k_wide]}}
    - {title: "RCFD's offline detection (action F1)", rows: [robot, mode], metric: detection.action.f1,
       digits: 3, filter: {algo: rcfd, element: act, variant: [default, netcheck, gcan32k_wide]}}
    - {title: "RCFD's offline detection (reward F1)", rows: [robot, mode], metric: detection.reward.f1,
       digits: 3, filter: {algo: rcfd, element: rew, variant: [default, netcheck, gcan32k_wide]}}
    - {title: "RDT's correction of actions (F1 over distinct transitions)", rows: [robot, mode],
       metric: correction.action.f1, digits: 3, filter: {algo: rdt, element: act}}
    - {title: "RDT's correction of rewards (F1 over distinct transitions)", rows: [robot, mode],
       metric: correction.reward.f1, digits: 3, filter: {algo: rdt, element: rew}}
  comparisons:
    - {title: "Table 1 on hopper, RCFD joint with the GCAN trained by L_consistency alone against IQL and RIQL",
       method: rcfd, against: [iql, riql], cells: [element], filter: {robot: hopper, mode: random,
       element: [obs, act, rew], variant: [default, joint_stopped_netcheck]}}
    - {title: "Table 1, RCFD against IQL and RIQL (the same budget)", method: rcfd, against: [iql, riql],
       cells: [robot, element], filter: {mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]}}
    - {title: "Table 1, RCFD against IQL and RIQL, the mean of the last three evaluations", method: rcfd,
       against: [iql, riql], metric: eval_curve.tail.3, cells: [robot, element],
       filter: {mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]}}
    - {title: "Table 1, RCFD against every baseline (CQL and RDT at 20k steps)", method: rcfd,
       against: [cql, iql, riql, rdt], cells: [robot, element], filter: {mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]}}
    - {title: "Table 1 on hopper, RCFD with the one objective (joint) against IQL and RIQL", method: rcfd,
       against: [iql, riql], cells: [element], filter: {robot: hopper, mode: random, element: [obs, act, rew],
       variant: [default, joint_netcheck]}}
    - {title: "Table 2, RCFD against IQL and RIQL (the same budget)", method: rcfd, against: [iql, riql],
       cells: [robot, element], filter: {mode: adversarial, variant: [default, netcheck, gcan32k_wide]}}
    - {title: "Table 2, RCFD against every baseline (CQL and RDT at 20k steps)", method: rcfd,
       against: [cql, iql, riql, rdt], cells: [robot, element], filter: {mode: adversarial, variant: [default, netcheck, gcan32k_wide]}}
    - {title: "All four at once, RCFD against IQL and RIQL", method: rcfd, against: [iql, riql], cells: [robot],
       filter: {element: "obs,act,rew,dyn", variant: [default, netcheck, gcan32k_wide]}}
  plots:
    - {file: paper-random-curves.png, title: "Random corruption: learning curves", panels: [robot, element],
       series: algo, filter: {mode: random, element: [obs, act, rew], variant: [default, netcheck, gcan32k_wide]}}
