# Two robots crossing in a corridor: a 14 m x 3 m corridor, closed at both ends. The first robot
# starts at the left end facing +x, its goal at the right end; a second Pioneer (robots[0])
# starts at the right end facing -x on the same line, its goal at the left end. Each maps the
# corridor with its own ring into its own grid and steers on its own; each ring sees the other
# robot, so each must make room for the other in the middle. docs/dynamic.md#other-robots.
name: Two robots crossing in a corridor
arena: {width: 14.0, height: 3.0}
start: {x: 1.0, y: 1.5, heading: 0}
goal: {x: 13.0, y: 1.5}
seed: 0
grid: {cell_size: 0.2}
controller: {type: planner}
limits: {max_time: 120.0}
robots:
  - start: [13.0, 1.5, 180]
    goal: [1.5, 1.5]
