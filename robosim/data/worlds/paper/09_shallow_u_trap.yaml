# Paper, Table 1, scenario 9: "A shallow U-shaped trap" (no figure).
# The same size as scene 8 (2.4 m deep, 3.2 m wide) but rotated: its arms run at 36.87 deg
# (direction (0.8, 0.6), about the start-goal direction of 35.8 deg), its mouth faces the
# start, and it sits further along the diagonal, which meets its closed end at the middle
# (10.2, 7.7).
name: "Scene 9: a shallow U-shaped trap, rotated along the diagonal"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[7.32, 7.54], [9.24, 8.98], [11.16, 6.42], [9.24, 4.98]]
seed: 9
