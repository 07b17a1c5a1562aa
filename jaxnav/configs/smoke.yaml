# Trains in seconds: for tests and for trying the pipeline end to end.
algo: ppo
env:
  num_worlds: 8
  max_steps: 50
  lidar: {num_beams: 8}
  scenario: {max_circles: 2, num_circles: [0, 2], max_segments: 4, num_walls: [0, 0]}
network: {hidden: [32, 32]}
ppo: {num_steps: 16, num_epochs: 2, num_minibatches: 2}
train:
  total_steps: 512
  updates_per_chunk: 2
  eval_every: 256
  eval_worlds: 8
  checkpoint_every: 256
  progress: false
  compile_cache: ""
