# Any-N multi-robot collision avoidance: one shared CADRL-style holonomic policy for 2 to
# 10 robots. Each world holds 10 robot slots and draws how many robots are present
# (env.agents_range); the absent ones are invisible and masked out of the losses. The
# 3 nearest neighbours go through a SARL-style attention encoder (network.neighbors),
# which takes any number of neighbour slots: evaluate with more (or fewer) than it
# trained with via env.observation.num_neighbors=K. Trains on random interacting
# crossings in open space; held-out evaluation on the 6-robot circle swap.
algo: ppo
env:
  num_agents: 10
  agents_range: [2, 10]
  num_worlds: 16
  dynamics: cadrl
  dt: 0.2
  max_steps: 150
  lidar: {num_beams: 24, max_range: 4.0}
  scenario: {name: crossings, arena: [10.0, 10.0], max_circles: 0, num_circles: [0, 0],
             max_segments: 4, num_walls: [0, 0], min_goal_distance: 3.0, clearance: 0.1}
  observation: {num_neighbors: 3}
  reward: {preset: progress, weights: {proximity: -1.0}}
network: {hidden: [256, 256], neighbors: attention, neighbor_hidden: [64, 64]}
ppo: {num_steps: 64, num_epochs: 4, num_minibatches: 4}
train:
  total_steps: 3000000
  eval_every: 250000
  checkpoint_every: 250000
  eval_worlds: 128
  # held-out evaluation (and the best checkpoint) on the 6-robot circle swap, all present
  eval_env: {num_agents: 6, agents_range: null, max_steps: 100,
             scenario: {name: circle-swap, swap_radius: 3.0}}
