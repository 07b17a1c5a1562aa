# Circle swap with 6 agents: CADRL-style holonomic agents on a 3 m ring, each heading for
# the antipodal point (the classic symmetric deadlock test). As in CADRL / GA3C-CADRL, the
# shared policy trains on random interacting crossings (4 agents, 3 nearest neighbours
# observed) and is evaluated, held out, on the 6-agent swap; training on the swap alone
# stalls in a symmetric deadlock (0% success at 400k steps, see benchmarks/RESULTS.md).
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
train:
  total_steps: 3000000
  eval_every: 250000
  checkpoint_every: 250000
  eval_worlds: 256
  # held-out evaluation (and the best checkpoint) on the 6-agent circle swap
  eval_env: {num_agents: 6, scenario: {name: circle-swap, swap_radius: 3.0}}
