# A TurtleBot3 burger in the shipped office map (maps/office.yaml: 10 x 8 m at 5 cm, four
# rooms off a corridor), SAC. Starts and goals are drawn anywhere in the reachable free
# space, so many trips go through a door and along the corridor. Point
# env.scenario.map at your own map.yaml (ROS map_server format) to train there.
algo: sac
env:
  num_agents: 1
  num_worlds: 32
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  max_steps: 400
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario: {name: map, map: maps/office.yaml, min_goal_distance: 1.0}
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
  checkpoint_every: 100000
  eval_worlds: 256
