# Single TurtleBot3 burger in a random obstacle field, Double + Dueling DQN over the
# 11 discrete actions (stop, full and half speed x five turn rates); sac.yaml's task.
algo: dqn
env:
  num_agents: 1
  num_worlds: 32
  dynamics: turtlebot3_burger
  actions: discrete11
  dt: 0.2
  max_steps: 200
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario: {name: random-obstacles, arena: [4.0, 4.0], num_circles: [2, 6], num_walls: [0, 2]}
  reward: {preset: progress, weights: {step: -0.01}}
network: {hidden: [256, 256], activation: relu}
dqn:
  double: true
  dueling: true
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 4
  warmup_steps: 5000
  learning_rate: 3.0e-4
  gamma: 0.99
  n_step: 3
  tau: 0.005
  target_update_every: 1
  epsilon_schedule: linear
  epsilon_start: 1.0
  epsilon_end: 0.02
  epsilon_steps: 100000
  huber_delta: 10.0  # rewards are not clipped (goal +10, collision -5)
  prioritized: true  # proportional, beta 0.4 -> 1
  anneal_lr: true
train:
  total_steps: 400000
  updates_per_chunk: 50
  eval_every: 100000
  checkpoint_every: 100000
  eval_worlds: 256
