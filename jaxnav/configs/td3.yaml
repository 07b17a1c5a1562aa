# Single TurtleBot3 burger in a random obstacle field, TD3 (twin critics, target policy
# smoothing, delayed actor updates); sac.yaml's task and budget.
algo: td3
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
network: {hidden: [256, 256], activation: relu}
td3:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 4
  warmup_steps: 5000
  learning_rate: 3.0e-4
  gamma: 0.99
  tau: 0.005
  n_step: 1
  twin: true
  policy_delay: 2
  target_noise: 0.2
  target_noise_clip: 0.5
  noise: gaussian
  noise_scale: 0.3
  noise_end: 0.05
  noise_schedule: linear
  noise_steps: 200000
train:
  total_steps: 300000
  updates_per_chunk: 50
  eval_every: 100000
  checkpoint_every: 100000
  eval_worlds: 256
