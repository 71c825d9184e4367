# Tests: a start facing away from the goal: the robot looks west, the person stands between it
# and the goal; the pair must turn round (5 m walk east).
name: facing_away
map: map.yaml
start: {x: 3.0, y: 3.0, theta: 3.14159}
person: {phi: 0.0}
goal: {x: 8.0, y: 3.0, theta: 0.0, tolerance: 0.5}
timeout_s: 90.0
seed: 0
