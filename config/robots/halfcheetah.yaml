# HalfCheetah: gym's HalfCheetah-v2 as D4RL recorded it (sources and numbers: docs/robots.md).
# Every field: docs/robot_spec.md.
name: halfcheetah
model: ../mjcf/halfcheetah.xml
root_body: torso
frame_skip: 5            # timestep 0.01 s: a control step of 0.05 s
max_episode_steps: 1000
observation:
  omit_positions: [rootx]
reward:
  source: terms
  forward_velocity: {joint: rootx, weight: 1.0}
  control_cost: 0.1      # times the sum of the squared (clipped) actions; it never terminates
reset_noise:
  qpos: {distribution: uniform, scale: 0.1}
  qvel: {distribution: normal, scale: 0.1}
reference_scores: {random: -280.178953, expert: 12135.0}
