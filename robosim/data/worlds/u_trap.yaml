# A shallow U-shaped trap: a 16 m x 12 m room, the robot starts in the lower-left corner facing +x
# and the goal is the upper-right grid cell. Across the straight line from start to goal stands a U
# of walls, 2.4 m (three 0.8 m grid cells) deep and 4 m wide, whose mouth faces the start (-x): a
# robot that steers straight for the goal drives into it and has to back out round an arm.
# Beyond it, a curved wall (a 120-degree arc) and a round post near the left wall.
name: A shallow U-shaped trap
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
goal: {x: 15.6, y: 11.6}
walls:
  # The U: top arm, back wall at x = 8.0, bottom arm; open toward -x.
  - points: [[5.6, 7.2], [8.0, 7.2], [8.0, 3.2], [5.6, 3.2]]
  - arc: {center: [11.0, 4.0], radius: 2.0, start: 0, end: 120}
  - circle: {center: [3.0, 8.0], radius: 0.3}
seed: 7
robot: {max_speed: 0.5, max_turn_rate: 90.0, max_accel: 1.0, max_turn_accel: 360.0}
sonar:
  divergence: 15.0
  rays: 11
  min_range: 0.1
  max_range: 5.0
  noise_std: 0.01
  noise_prop: 0.0
  dropout: 0.0
  specular: false
  specular_angle: 70.0
grid: {cell_size: 0.8, rule: dsmh, eps: 0.2, kappa: 1.0, variant: corrected, angular_weighting: false}
controller: {type: reactive, params: {}}
limits: {max_time: 300.0, dt: 0.1, goal_tolerance: 0.4}
