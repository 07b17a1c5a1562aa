# Decentralized multi-robot collision avoidance: 4 CADRL-style holonomic agents on random
# interacting crossings, one parameter-shared policy with the 3 nearest neighbours observed.
algo: ppo
env:
  num_agents: 4
  num_worlds: 32
  dynamics: cadrl
  dt: 0.2
  max_steps: 100
  lidar: {num_beams: 24, max_range: 4.0}
  scenario: {name: crossings, arena: [8.0, 8.0], max_circles: 0, num_circles: [0, 0],
             max_segments: 4, num_walls: [0, 0], min_goal_distance: 3.0, clearance: 0.1}
  observation: {num_neighbors: 3}
  reward: {preset: progress, weights: {proximity: -1.0}}
network: {hidden: [256, 256]}
ppo: {num_steps: 64, num_epochs: 4, num_minibatches: 4}
train: {total_steps: 3000000, eval_every: 250000, checkpoint_every: 250000, eval_worlds: 128}
