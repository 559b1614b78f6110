# Paper, Table 1, scenario 11: "A shallow U-shaped trap; A straight wall". This matches the
# text's description of Figure 6 ("a shallow U-shaped trap which depth is about three grids
# and a straight wall"), although Table 1's note assigns Figure 6 to scenario 8.
# A shallow U (2.4 m deep, 3.2 m wide) with its arms at 53.13 deg (direction (0.6, 0.8)),
# mouth toward the start, on the start-goal diagonal (which meets its closed end at
# (7.68, 5.88)); beyond it, toward the goal, a 4.8 m vertical straight wall that also
# crosses the diagonal (at (11.5, 8.64)).
name: "Scene 11: a shallow U-shaped trap and a straight wall"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[4.96, 4.92], [6.4, 6.84], [8.96, 4.92], [7.52, 3.0]]   # the U
  - points: [[11.5, 5.0], [11.5, 9.8]]                                 # the straight wall
seed: 11
