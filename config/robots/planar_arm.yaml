# A two-link planar arm (planar_arm.urdf) that must raise itself into a pose and hold it against
# gravity: rcfd's example of a robot that is not built in. Every field: docs/robot_spec.md.
name: planar_arm
model: planar_arm.urdf
root_body: base
frame_skip: 10           # MuJoCo's default timestep 0.002 s: a control step of 0.02 s (50 Hz)
max_episode_steps: 200
actuators:               # a URDF has no motors: torque = gear x action, action in [-1, 1]
  - {joint: shoulder, gear: 15}
  - {joint: elbow, gear: 8}
reward:
  source: terms
  pose_cost: {weight: 1.0, target: {shoulder: 1.2, elbow: -0.8}}
  control_cost: 0.01
reset_noise:
  qpos: {distribution: uniform, scale: 0.5}
  qvel: {distribution: uniform, scale: 0.1}
# measured: a uniform random policy, and the SAC policy that collected
# bags/planar_arm-full-replay.bag (30,000 steps), 20 episodes each with rcfd eval --seed 0
reference_scores: {random: -663.91, expert: -8.02}
