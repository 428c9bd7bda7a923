# The sequence models on the hopper medium-replay log: RDT (the paper's strongest baseline under
# random corruption) clean and with actions or rewards corrupted (RIQL's protocol, rate 0.3,
# scale 1.0), its correction scored against the CorruptionRecords, and plain DT clean as the
# reference row; 10,000 steps (RDT's code trains 100,000: see docs/results/sequence-models.md).
#   rcfd sweep run sweeps/sequence.yaml; rcfd sweep report sweeps/sequence.yaml
name: sequence
results: docs/results/sweeps/sequence.jsonl
work: runs/sweeps/sequence
run: {eval_every: 2500, eval_episodes: 10}
slurm: {cpus: 1, time: "02:00:00"}
axes:
  robot: hopper
  steps: 10000
  seed: 0
grids:
  - {algo: rdt, element: none}
  - {algo: rdt, element: act, mode: random}
  - {algo: dt, element: none}
  - {algo: rdt, element: rew, mode: random}
report:
  out: docs/results/sweeps
  title: "DT and RDT at 10k steps"
  description: >-
    Hopper medium-replay log (clean, or one element corrupted at rate 0.3, scale 1.0, RIQL's
    protocol); 10,000 gradient steps of 64 windows of 20 steps; normalised score of the final
    evaluation over 10 episodes, served through the bundle (context kept, return-to-go counted
    down from 3600).
  tables:
    - {title: "Normalised score", rows: [element], columns: algo, metric: final_normalized, digits: 1,
       order: {algo: [dt, rdt], element: [none, act, rew]}}
    - {title: "RDT's correction of actions on the log with corrupted actions: precision", rows: [element],
       metric: correction.action.precision, digits: 3, filter: {algo: rdt, element: act}}
    - {title: "RDT's correction of actions on the log with corrupted actions: recall", rows: [element],
       metric: correction.action.recall, digits: 3, filter: {algo: rdt, element: act}}
    - {title: "RDT's correction of rewards on the log with corrupted rewards: precision", rows: [element],
       metric: correction.reward.precision, digits: 3, filter: {algo: rdt, element: rew}}
    - {title: "RDT's correction of rewards on the log with corrupted rewards: recall", rows: [element],
       metric: correction.reward.recall, digits: 3, filter: {algo: rdt, element: rew}}
    - {title: "Logged actions RDT replaced (distinct transitions; on the clean log every one is a false correction)",
       rows: [element], metric: correction.action.transitions_corrected, digits: 0, filter: {algo: rdt}}
    - {title: "Logged rewards RDT replaced (distinct transitions)", rows: [element],
       metric: correction.reward.transitions_corrected, digits: 0, filter: {algo: rdt}}
    - {title: "Training steps per second (one thread)", rows: [element], columns: algo, metric: steps_per_s,
       digits: 2, order: {algo: [dt, rdt]}}
  plots:
    - {file: sequence-curves.png, title: "DT and RDT: learning curves", panels: [element], series: algo}
