# Paper, Table 1, scenario 3: "A straight wall" (no figure).
# One straight 6.2 m wall perpendicular to the start-goal diagonal, crossing it near its
# middle point (8.0, 6.1).
name: "Scene 3: a straight wall"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[6.2, 8.6], [9.8, 3.6]]
seed: 3
