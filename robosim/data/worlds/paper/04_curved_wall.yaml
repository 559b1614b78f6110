# Paper, Table 1, scenario 4: "A wall with a certain curved shape" (no figure).
# A 170-degree arc of radius 3 m (about 8.9 m of wall) centred on the start-goal diagonal,
# bulging toward the start: the robot meets its convex side where the diagonal crosses it
# (about (7.4, 5.6)).
name: "Scene 4: a curved wall"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - arc: {center: [9.8, 7.4], radius: 3.0, start: 130, end: 300}   # ends (7.87, 9.70) and (11.30, 4.80)
seed: 4
