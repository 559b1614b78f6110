# Paper, Table 1, scenario 2: "A wall with two right angle" (no figure).
# One polyline with two right angles: a bracket "[" whose back (4.5 m) stands across the
# start-goal diagonal with its closed side toward the start; the 2.5 m arms point away
# from the start (toward +x), so it is a barrier, not a trap.
name: "Scene 2: a wall with two right angles"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[8.5, 3.0], [6.0, 3.0], [6.0, 7.5], [8.5, 7.5]]   # diagonal hits the back at (6, 4.67)
seed: 2
