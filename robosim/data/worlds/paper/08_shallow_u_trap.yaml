# Paper, Table 1, scenario 8: "A shallow U-shaped trap". Table 1's note says scenario 8 is
# Figure 6, but the text describes Figure 6 as "a shallow U-shaped trap which depth is about
# three grids and a straight wall" -- which is scenario 11; see 11_*.yaml.
# An axis-aligned U, 2.4 m (3 cells) deep and 3.2 m (4 cells) wide, open toward -x (toward
# the start); the start-goal diagonal enters the mouth and meets the closed end at (9, 6.83).
name: "Scene 8: a shallow U-shaped trap"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[6.6, 7.6], [9.0, 7.6], [9.0, 4.4], [6.6, 4.4]]
seed: 8
