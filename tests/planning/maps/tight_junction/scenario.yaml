# A 1.2 m corridor turning 90 degrees left: the person fits round the corner, the pair does not.
name: tight_junction
map: map.yaml
start: {x: 2.0, y: 0.8, theta: 0.0}  # robot pose [m, m, rad]
person: {phi: 0.0}                   # straight behind the robot, at the leash length
goal: {x: 7.2, y: 6.5, tolerance: 0.5}  # any final heading
timeout_s: 30.0
seed: 0
