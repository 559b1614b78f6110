# Paper, Table 1, scenario 1: "Wall with a right angle : 2(number)" (no figure).
# Two separate L-shaped walls, both across the start-goal diagonal: the first has its
# concave corner toward the start (the robot meets the inside of the L), the second turns
# its convex corner toward the robot.
name: "Scene 1: two walls with a right angle"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[4.0, 5.5], [6.0, 5.5], [6.0, 3.0]]     # L, corner (6, 5.5); diagonal hits the vertical leg
  - points: [[10.0, 9.5], [10.0, 6.0], [12.5, 6.0]]  # L, corner (10, 6); diagonal hits the vertical leg
seed: 1
