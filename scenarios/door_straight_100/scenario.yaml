# Tests: a straight 1.0 m doorway between two rooms, the door on the line from start to goal.
name: door_straight_100
map: map.yaml
start: {x: 3.0, y: 4.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 11.0, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 90.0
seed: 0
