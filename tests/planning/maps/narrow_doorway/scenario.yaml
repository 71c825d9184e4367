# Two rooms joined by a 0.3 m gap: the goal in the second room is unreachable for the person.
name: narrow_doorway
map: map.yaml
start: {x: 2.6, y: 2.5, theta: 0.0}   # robot pose [m, m, rad]
person: {phi: 0.0}                    # straight behind the robot, at the leash length
goal: {x: 7.0, y: 2.5, tolerance: 0.5}   # any final heading
timeout_s: 30.0
seed: 0
