algo: ppo
env:
  num_agents: 10
  agents_range:
  - 2
  - 10
  num_worlds: 16
  dynamics: cadrl
  actions: continuous
  dt: 0.2
  max_steps: 200
  goal_tolerance: 0.2
  autoreset: true
  lidar:
    num_beams: 24
    fov: 6.283185307179586
    max_range: 4.0
    min_range: 0.12
  robot:
    radius:
    - 0.2
    - 0.8
    max_v:
    - 0.5
    - 1.5
    min_v: null
    max_w: null
    max_acc_v: null
    max_acc_w: null
  scenario:
    name: crossings
    arena:
    - 10.0
    - 10.0
    max_segments: 4
    max_circles: 0
    num_circles:
    - 0
    - 0
    num_walls:
    - 0
    - 0
    circle_radius:
    - 0.1
    - 0.3
    wall_length:
    - 0.5
    - 1.5
    clearance: 0.1
    min_goal_distance: 3.0
    swap_radius: 2.0
    file: ''
    bank_size: 0
    max_pedestrians: 0
    num_pedestrians:
    - 0
    - 0
    pedestrian_speed:
    - 0.3
    - 0.8
    pedestrian_radius:
    - 0.2
    - 0.3
    pedestrian_motion: policy
    num_waypoints: 4
    pedestrian_file: ''
    pedestrian_margin: 0.1
    grid_fill: 0.3
    cell_size: 1.0
    grid_primitive: boxes
    max_boxes: 0
    rooms:
    - 2
    - 2
    door_width: 0.9
    corridor_width: 1.2
    failure_bank: ''
    failure_weight: 3.0
    map: ''
    maps: []
    map_unknown: obstacle
    starts: []
    goals: []
    mix:
    - name: crossings
      weight: 0.55
    - name: circle-swap
      arena:
      - 12.0
      - 12.0
      swap_radius: 4.5
      weight: 0.2
    - name: crossings
      max_pedestrians: 6
      num_pedestrians:
      - 3
      - 6
      weight: 0.1
    - name: random-obstacles
      arena:
      - 8.0
      - 8.0
      min_goal_distance: 4.0
      max_pedestrians: 10
      num_pedestrians:
      - 6
      - 10
      weight: 0.15
  observation:
    num_neighbors: 6
    frame_stack: 1
    hide_beyond_goal: 0.0
    neighbor_kind: false
  reward:
    preset: progress
    weights:
      proximity: -1.0
      collision: -15.0
      step: -0.01
    proximity_threshold: 0.2
    approach_radius: 1.0
    geodesic_cells: 48
  sensors:
    range_noise:
    - 0.01
    - 0.02
    range_scale:
    - 1.0
    - 1.0
    angle_offset:
    - 0.0
    - 0.0
    dropout: 0.05
    dropout_value: max
    obs_latency:
    - 0.0
    - 0.0
    act_latency:
    - 0.0
    - 0.1
    odom_noise: 0.02
    track_dropout: 0.0
    tracks_lost: 0.0
  safety:
    shield: false
    stop_distance: 0.2
    front_arc: 0.5236
    penalty: 0.0
  randomize: {}
network:
  hidden:
  - 256
  - 256
  activation: tanh
  lidar_encoder: mlp
  conv_channels:
  - 16
  - 16
  conv_kernel: 5
  neighbors: attention
  neighbor_hidden:
  - 64
  - 64
  neighbor_pool: mean
ppo:
  num_steps: 64
  num_epochs: 4
  num_minibatches: 4
  learning_rate: 0.0003
  anneal_lr: true
  gamma: 0.99
  gae_lambda: 0.95
  clip_eps: 0.2
  clip_value: true
  vf_coef: 0.5
  ent_coef: 0.0
  max_grad_norm: 0.5
  target_kl: null
  init_log_std: -0.5
  action_bound: box
  normalize_obs: true
  scale_rewards: false
sac:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 1
  warmup_steps: 10000
  learning_rate: 0.0003
  gamma: 0.99
  tau: 0.005
  n_step: 1
  prioritized: false
  priority_alpha: 0.6
  priority_beta: 0.4
  priority_eps: 0.001
  normalize_obs: true
  anneal_lr: false
  checkpoint_buffer: false
  alpha: auto
  init_alpha: 0.1
  target_entropy: null
  alpha_boundaries: []
  alpha_values: []
dqn:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 1
  warmup_steps: 10000
  learning_rate: 0.0003
  gamma: 0.99
  tau: 0.005
  n_step: 1
  prioritized: false
  priority_alpha: 0.6
  priority_beta: 0.4
  priority_eps: 0.001
  normalize_obs: true
  anneal_lr: false
  checkpoint_buffer: false
  double: true
  dueling: true
  huber_delta: 1.0
  target_update_every: 1
  max_grad_norm: 10.0
  epsilon_schedule: linear
  epsilon_start: 1.0
  epsilon_end: 0.02
  epsilon_steps: 50000
td3:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 1
  warmup_steps: 10000
  learning_rate: 0.0003
  gamma: 0.99
  tau: 0.005
  n_step: 1
  prioritized: false
  priority_alpha: 0.6
  priority_beta: 0.4
  priority_eps: 0.001
  normalize_obs: true
  anneal_lr: false
  checkpoint_buffer: false
  twin: true
  policy_delay: 2
  target_noise: 0.2
  target_noise_clip: 0.5
  noise: gaussian
  noise_scale: 0.3
  noise_end: 0.05
  noise_schedule: linear
  noise_steps: 200000
  noise_decay: null
  ou_theta: 0.15
  actor_learning_rate: null
ddpg:
  buffer_size: 300000
  batch_size: 256
  num_steps: 1
  gradient_steps: 1
  warmup_steps: 10000
  learning_rate: 0.0003
  gamma: 0.99
  tau: 0.005
  n_step: 1
  prioritized: false
  priority_alpha: 0.6
  priority_beta: 0.4
  priority_eps: 0.001
  normalize_obs: true
  anneal_lr: false
  checkpoint_buffer: false
  twin: false
  policy_delay: 1
  target_noise: 0.0
  target_noise_clip: 0.5
  noise: gaussian
  noise_scale: 0.3
  noise_end: 0.05
  noise_schedule: linear
  noise_steps: 200000
  noise_decay: 0.99999
  ou_theta: 0.15
  actor_learning_rate: null
train:
  total_steps: 1900000
  seed: 1
  num_seeds: 1
  run_dir: /work/runs/r15s1
  resume: false
  updates_per_chunk: 4
  eval_every: 250000
  eval_worlds: 128
  checkpoint_every: 100000
  keep_checkpoints: 3
  progress: false
  tensorboard: false
  compile_cache: ~/.cache/jaxnav/xla
  eval_env:
    num_agents: 10
    agents_range: null
    max_steps: 200
    scenario:
      name: crossings
      arena:
      - 12.0
      - 12.0
      min_goal_distance: 3.0
  curriculum:
    mode: none
    promote_at: 0.8
    window: 200
    floor: 0.05
    cap: 1.0
  devices: all
  coordinator: ''
  num_processes: 0
  process_id: -1
