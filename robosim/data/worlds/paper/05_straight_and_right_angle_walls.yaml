# Paper, Table 1, scenario 5: "A straight wall; A wall with a right angle; (they are
# adjacent to each other)" (no figure).
# An L-shaped wall whose 4.5 m vertical leg crosses the start-goal diagonal, and a 3 m
# straight wall running toward the start from the middle of that leg, ending 0.3 m short
# of it (a 0.2 m clear gap, narrower than the 0.38 m robot). Together they form a
# 90-degree pocket open toward the start, just below where the diagonal meets the L.
name: "Scene 5: a straight wall and a wall with a right angle, adjacent"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[3.5, 5.5], [6.5, 5.5]]                 # the straight wall
  - points: [[6.8, 7.5], [6.8, 3.0], [9.5, 3.0]]     # the L, corner (6.8, 3); diagonal hits it at (6.8, 5.24)
seed: 5
