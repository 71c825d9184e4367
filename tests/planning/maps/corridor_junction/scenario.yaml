# A 1.5 m corridor turning 90 degrees left after 6 m (issue 10's stall at a building junction).
name: corridor_junction
map: map.yaml
start: {x: 2.0, y: 0.95, theta: 0.0}  # robot pose [m, m, rad]
person: {phi: 0.0}                    # straight behind the robot, at the leash length
goal: {x: 7.05, y: 6.5, tolerance: 0.5}  # any final heading
timeout_s: 80.0
seed: 0
