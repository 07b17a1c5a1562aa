# sac.yaml trained with sensor and actuator realism on (the robustness sweep of
# python -m jaxnav.eval robustness=true: noise, drift, offset, latency, dropout, odometry).
algo: sac
env:
  num_agents: 1
  num_worlds: 32
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  max_steps: 200
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario: {name: random-obstacles, arena: [4.0, 4.0], num_circles: [2, 6], num_walls: [0, 2]}
  reward: {preset: progress, weights: {step: -0.01}}
  sensors:
    range_noise: [0.01, 0.02]
    range_scale: [0.96, 1.0]
    angle_offset: [-0.06, 0.06]
    dropout: 0.05
    dropout_value: max  # inf would reach the observation normalizer's statistics
    act_latency: [0.0, 0.1]
    odom_noise: 0.02
network: {hidden: [256, 256], activation: relu}
sac:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 4
  warmup_steps: 5000
  learning_rate: 3.0e-4
  gamma: 0.99
  tau: 0.005
  alpha: auto
  init_alpha: 0.1
train:
  total_steps: 300000
  updates_per_chunk: 50
  eval_every: 100000
  checkpoint_every: 100000
  eval_worlds: 256
