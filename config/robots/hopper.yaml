# Hopper: gym's Hopper-v2 as D4RL recorded it (sources and numbers: docs/robots.md).
# Every field: docs/robot_spec.md.
name: hopper
model: ../mjcf/hopper.xml
root_body: torso
frame_skip: 4            # timestep 0.002 s: a control step of 0.008 s
max_episode_steps: 1000
observation:
  omit_positions: [rootx]
  velocity_clip: 10
reward:
  source: terms
  forward_velocity: {joint: rootx, weight: 1.0}
  alive_bonus: 1.0       # paid on every step, the terminating one included
  control_cost: 1.0e-3   # times the sum of the squared (clipped) actions
termination:
  healthy_range: {rootz: [0.7, .inf], rooty: [-0.2, 0.2]}
  state_limit: {bound: 100, skip_positions: [rootx, rootz]}
reset_noise:
  qpos: {distribution: uniform, scale: 5.0e-3}
  qvel: {distribution: uniform, scale: 5.0e-3}
reference_scores: {random: -20.272305, expert: 3234.3}
