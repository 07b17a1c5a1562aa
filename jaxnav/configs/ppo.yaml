# Single TurtleBot3 burger in a random obstacle field (the single-robot default).
env:
  num_agents: 1
  num_worlds: 64
  dynamics: turtlebot3_burger
  actions: continuous
  dt: 0.2
  max_steps: 200
  lidar: {num_beams: 24, fov: 6.283185307179586, max_range: 3.5, min_range: 0.12}
  scenario: {name: random-obstacles, arena: [4.0, 4.0], num_circles: [2, 6], num_walls: [0, 2]}
  reward: {preset: progress}
