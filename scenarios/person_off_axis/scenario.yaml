# Tests: a person starting off the leash axis (1.3 rad to the robot's left, leash slack at
# 1.0 m), then a 1.2 m door above the line to the goal.
name: person_off_axis
map: map.yaml
start: {x: 3.0, y: 3.5, theta: 0.0}
person: {phi: 1.3, l: 1.0}
goal: {x: 9.5, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 120.0
seed: 0
