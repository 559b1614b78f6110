# Paper, Table 1, scenario 6: "A straight wall; A wall with an angle of about 45 degree;
# (they are adjacent to each other)" (no figure).
# Read like scenario 5's "a wall with a right angle" (an L): a wall whose two arms meet at
# about 45 degrees (a V), beside a straight wall. The layout mirrors scenario 5: a 3 m straight
# wall at y = 5.5 stops 0.3 m short of the V's 4.5 m vertical arm at x = 6.8 (crossed by the
# start-goal diagonal at y = 5.24); the V's second arm leaves the arm's foot (6.8, 3.0) at 45
# degrees, 2.7 m long, opening away from the start.
name: "Scene 6: a straight wall and a wall with a 45-degree angle, adjacent"
arena: {width: 16.0, height: 12.0}
start: {x: 1.2, y: 1.2, heading: 0}
# goal omitted: default = centre of the upper-right 80 cm cell (15.6, 11.6)
walls:
  - points: [[3.5, 5.5], [6.5, 5.5]]                 # the straight wall
  - points: [[6.8, 7.5], [6.8, 3.0], [8.71, 4.91]]   # the V: vertical arm, then 45 degrees
seed: 6
