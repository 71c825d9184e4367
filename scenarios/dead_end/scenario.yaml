# Tests: a dead end: the corridor on the line to the goal ends blind; the way in is the upper
# corridor, 5 m round.
name: dead_end
map: map.yaml
start: {x: 2.5, y: 4.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 13.5, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 150.0
seed: 0
