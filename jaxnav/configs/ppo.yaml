# Single TurtleBot3 burger in a random obstacle field (the single-robot PPO default).
algo: ppo
env:
  num_agents: 1
  num_worlds: 64
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  max_steps: 200
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario: {name: random-obstacles, arena: [4.0, 4.0], num_circles: [2, 6], num_walls: [0, 2]}
  # a small time penalty: waiting in front of an obstacle is never free
  reward: {preset: progress, weights: {step: -0.01}}
network: {hidden: [256, 256], activation: tanh}
ppo:
  num_steps: 128
  num_epochs: 4
  num_minibatches: 4
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_eps: 0.2
  ent_coef: 0.0
train:
  total_steps: 4000000
  eval_every: 250000
  checkpoint_every: 250000
