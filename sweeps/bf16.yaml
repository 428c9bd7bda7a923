# bf16 products against float32 in learning: IQL on the clean hopper log, 20,000 steps, three
# seeds, with each precision (`rcfd train --matmul bf16` uses the CPU's bf16 kernel: AMX or
# AVX512-BF16; the result records which). Timings in docs/results/engine-speed.md.
#   rcfd sweep run sweeps/bf16.yaml; rcfd sweep report sweeps/bf16.yaml
name: bf16
# 2: every algorithm standardises states, CQL and EDAC at 3 x 256, RIQL per task (a change of the
# defaults that changes results)
code_version: "2"
results: docs/results/sweeps/bf16.jsonl
work: runs/sweeps/bf16
run: {eval_every: 5000, eval_episodes: 10}
slurm: {cpus: 1, time: "00:30:00"}
axes:
  robot: hopper
  element: none
  algo: iql
  seed: [0, 1, 2]
  steps: 20000
  matmul: [fp32, bf16]
report:
  out: docs/results/sweeps
  title: "bf16 products and learning"
  description: >-
    IQL on the clean hopper medium-replay log, 20,000 steps, evaluated over 10 episodes every
    5,000 steps; the same runs with float32 and with bf16 products (operands rounded to bfloat16,
    float32 sums).
  tables:
    - {title: "Normalised score", rows: [algo], columns: matmul, metric: final_normalized, digits: 1,
       order: {matmul: [fp32, bf16]}}
    - {title: "Training steps per second (one thread)", rows: [algo], columns: matmul, metric: steps_per_s,
       digits: 0, order: {matmul: [fp32, bf16]}}
