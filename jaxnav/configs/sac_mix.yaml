# Single TurtleBot3 burger, SAC, trained on a mixture of the single-robot worlds with a
# ladder curriculum: each stage opens once the one before it succeeds 80% of the time
# over its last 200 training episodes; mastered stages are rehearsed at 5% each
# (README "World mixtures and curricula"). Sensors, network and learner as sac.yaml.
algo: sac
env:
  num_agents: 1
  num_worlds: 32
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  max_steps: 300  # the 6-8 m worlds need more than sac.yaml's 200 steps at 0.22 m/s
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario:
    # every entry inherits these fields; the worlds are padded to the largest entry
    # (16 walls: corridor; 9 pillars: turtlebot3-world; 4 pedestrians: stage4)
    name: random-obstacles
    arena: [4.0, 4.0]
    num_circles: [0, 0]  # the random-obstacles entry draws its own pillars and walls
    num_walls: [0, 0]
    mix:  # the ladder's order
      - {name: stage1}
      - {name: stage2, max_circles: 4}
      - {name: random-obstacles, num_circles: [2, 6], num_walls: [0, 2]}
      - {name: turtlebot3-world, max_circles: 9}
      - {name: stage3}
      - {name: rooms, arena: [6.0, 6.0], rooms: [2, 2], max_segments: 12}
      - {name: corridor, arena: [6.0, 5.0], rooms: [3, 1], max_segments: 16}
      - {name: stage5, arena: [8.0, 6.0], max_segments: 11, max_circles: 3}
      - {name: stage4, max_pedestrians: 4, num_pedestrians: [4, 4]}
  reward: {preset: progress, weights: {step: -0.01}}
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
  checkpoint_every: 50000
  eval_worlds: 256
  curriculum: {mode: ladder, promote_at: 0.8, window: 200, floor: 0.05}
