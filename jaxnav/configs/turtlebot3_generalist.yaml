# The shipped TurtleBot3 generalist (jaxnav/policies/turtlebot3-generalist): one burger
# policy for every single-robot indoor world. SAC (sac.yaml's tuned learner) on a mixture
# of the nine single-robot worlds, all open from the start and weighted by how often
# each still fails (train.curriculum mode success, no entry above a quarter of the
# draws), with the realism wrappers on (sac_realism.yaml's sensors) so the robustness
# sweep holds, and two smoothness terms. Reproduce:
# scripts/train_pretrained.sh (README "Pretrained policies").
algo: sac
env:
  num_agents: 1
  num_worlds: 32
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  # the suites' time limit is 3x the longest straight trip at 0.22 m/s (~400 steps on
  # the 6 m worlds); 400 steps leaves detours room to finish in training too
  max_steps: 400
  lidar: {num_beams: 36, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario:
    # every entry inherits these fields; the worlds are padded to the largest entry
    name: random-obstacles
    arena: [4.0, 4.0]
    num_circles: [0, 0]
    num_walls: [0, 0]
    mix:
      - {name: random-obstacles, num_circles: [2, 6], num_walls: [0, 2]}
      - {name: stage1}
      - {name: stage2, max_circles: 4}
      - {name: stage3}
      - {name: turtlebot3-world, max_circles: 9}
      - {name: rooms, arena: [6.0, 6.0], rooms: [2, 2], max_segments: 12}
      - {name: corridor, arena: [6.0, 5.0], rooms: [3, 1], max_segments: 16}
      - {name: stage5, arena: [8.0, 6.0], max_segments: 11, max_circles: 3}
      # moving discs several times the burger's speed: half weight (and the curriculum's
      # cap), so an entry no policy solves cannot take the budget
      - {name: stage4, max_pedestrians: 4, num_pedestrians: [4, 4], weight: 0.5}
  # angular_change: |delta omega| per step (rad/s) against bang-bang steering;
  # centripetal: |v * omega| (m/s^2), free to turn in place, against wide arcs
  reward:
    preset: progress
    weights: {step: -0.01, collision: -15.0, angular_change: -0.02, centripetal: -0.05}
  sensors:
    range_noise: [0.01, 0.02]
    range_scale: [0.96, 1.0]
    angle_offset: [-0.06, 0.06]
    dropout: 0.05
    dropout_value: max
    act_latency: [0.0, 0.1]
    odom_noise: 0.02
network: {hidden: [256, 256], activation: relu}
sac:
  buffer_size: 1000000
  batch_size: 256
  num_steps: 1
  gradient_steps: 4
  warmup_steps: 5000
  learning_rate: 3.0e-4
  gamma: 0.99
  tau: 0.005
  alpha: auto
  init_alpha: 0.1
  n_step: 3
train:
  total_steps: 2000000  # the shipped run: 43 min on a 2-core CPU shared with another run
  updates_per_chunk: 50
  eval_every: 250000
  checkpoint_every: 100000
  eval_worlds: 256
  # without the cap stage4 took 40-50% of the draws and still did not improve
  curriculum: {mode: success, window: 200, floor: 0.03, cap: 0.25}
