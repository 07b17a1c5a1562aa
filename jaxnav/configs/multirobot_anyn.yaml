# The shipped any-N multi-robot policy (jaxnav/policies/multirobot-anyn): one shared
# CADRL-style holonomic policy for 2 to 20 robots. ppo_anyn.yaml's recipe (10 robot
# slots, 2-10 present per world, SARL-style attention over the neighbours) trained with
# the crossing suites' robots (radius 0.2-0.8 m, top speed 0.5-1.5 m/s drawn per robot),
# on a mixture of random crossings, circle swaps and crossings among ORCA pedestrians,
# with the realism wrappers on. Round 2 (benchmarks/RESULTS.md): 6 neighbour slots instead
# of 3, collision -15 instead of -5, a small time penalty and a crowd entry. Round 15:
# 1.9M steps (55 min), exported behind the velocity filter (velocity_filter=on).
# Reproduce: scripts/train_pretrained.sh.
algo: ppo
env:
  num_agents: 10
  agents_range: [2, 10]
  num_worlds: 16
  dynamics: cadrl
  dt: 0.2
  max_steps: 200
  robot: {radius: [0.2, 0.8], max_v: [0.5, 1.5]}
  lidar: {num_beams: 24, max_range: 4.0}
  scenario:
    name: crossings
    arena: [10.0, 10.0]
    max_circles: 0
    num_circles: [0, 0]
    max_segments: 4
    num_walls: [0, 0]
    min_goal_distance: 3.0
    clearance: 0.1
    # the pedestrians of the third entry avoid everyone with ORCA (as in the crowd suites)
    pedestrian_motion: policy
    pedestrian_speed: [0.3, 0.8]
    num_waypoints: 4
    mix:
      - {name: crossings, weight: 0.55}
      - {name: circle-swap, arena: [12.0, 12.0], swap_radius: 4.5, weight: 0.2}
      # robots crossing among 3-6 pedestrians
      - {name: crossings, max_pedestrians: 6, num_pedestrians: [3, 6], weight: 0.1}
      # robots among 6-10 pedestrians in the crowd suites' 8 m square; the world's 2-10
      # robots all come, which makes it denser than crowd-10: 10-25% success in training.
      # 1-2 robots (the entry's own agents_range) did not help crowd-10 and cost circle-20,
      # with the old pedestrians and with their margin (RESULTS rounds 5 and 13;
      # benchmarks/pretrained/multirobot_anyn_round3.yaml, multirobot_anyn_round13.yaml)
      - {name: random-obstacles, arena: [8.0, 8.0], min_goal_distance: 4.0, max_pedestrians: 10,
         num_pedestrians: [6, 10], weight: 0.15}
  # pedestrians marked in the slots (observation.neighbor_kind) did not help either
  # (RESULTS round 14; benchmarks/pretrained/multirobot_anyn_round14.yaml)
  observation: {num_neighbors: 6}
  reward: {preset: progress, weights: {proximity: -1.0, collision: -15.0, step: -0.01}}
  sensors:
    range_noise: [0.01, 0.02]
    dropout: 0.05
    dropout_value: max
    act_latency: [0.0, 0.1]
    odom_noise: 0.02
network: {hidden: [256, 256], neighbors: attention, neighbor_hidden: [64, 64]}
ppo: {num_steps: 64, num_epochs: 4, num_minibatches: 4}
train:
  # the shipped run (round 15): 1,900,544 steps in 55 min, alone on 2 cores; seed 0 at
  # 2.5M steps (76 min) shipped until then; train.seed=2 (round 16): 59 min, shared,
  # crossing-4 / crossing-10 failures 3.0 / 5.5% behind the filter (seed 1: 1.7 / 3.5%)
  total_steps: 1900000
  seed: 1
  eval_every: 250000
  checkpoint_every: 100000
  eval_worlds: 128
  # held-out evaluation (and the best checkpoint): all 10 robots in a 12 m arena; eval_env
  # merges over the training scenario, so the mixture (pedestrians included) stays
  eval_env: {num_agents: 10, agents_range: null, max_steps: 200,
             scenario: {name: crossings, arena: [12.0, 12.0], min_goal_distance: 3.0}}
