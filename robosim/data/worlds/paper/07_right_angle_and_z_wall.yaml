# Paper, Table 1, scenario 7: "A wall with a right angle; A Z-shaped wall" -- Figure 5
# ("Result of test1": "a wall with a right angle and a Z-shaped wall").
# An L-shaped wall whose vertical leg crosses the start-goal diagonal first, then further on
# a Z-shaped wall (three segments, two right angles: top arm, 3 m middle, bottom arm) whose
# middle segment crosses the diagonal.
name: "Scene 7: a wall with a right angle and a Z-shaped wall"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[5.0, 6.5], [5.0, 3.0], [8.0, 3.0]]                   # the L; diagonal hits it at (5, 3.94)
  - points: [[8.5, 8.5], [10.5, 8.5], [10.5, 5.5], [12.5, 5.5]]    # the Z; diagonal hits it at (10.5, 7.92)
seed: 7
