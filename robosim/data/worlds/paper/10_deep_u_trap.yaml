# Paper, Table 1, scenario 10: "A deep U-shaped trap" -- the one scenario where the paper's
# method fails (no figure).
# A U with 6.4 m (8 cells) arms and a 3.2 m (4 cells) wide mouth, its arms along the
# direction (0.8, 0.6) (36.87 deg, about the start-goal direction), mouth toward the start
# at about 6 m from it; the start-goal diagonal runs down the middle of the U and meets the
# closed end at (11.28, 8.48). Outside the U there is at least 1.6 m to the border all round,
# so a planner can go around it.
name: "Scene 10: a deep U-shaped trap"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[5.2, 5.92], [10.32, 9.76], [12.24, 7.2], [7.12, 3.36]]
seed: 10
