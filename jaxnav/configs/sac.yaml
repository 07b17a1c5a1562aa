# Single TurtleBot3 burger in a random obstacle field, SAC (the README's main job).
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
  # collisions cost 15 (not the preset's 5): halves held-out collisions (RESULTS, issue 12)
  reward: {preset: progress, weights: {step: -0.01, collision: -15.0}}
network: {hidden: [128, 128], activation: relu}  # 256-256 learns no better, 2.4x slower
sac:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 4
  n_step: 3  # 3-step returns: 90% training success in half the env steps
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
