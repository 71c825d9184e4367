# Tests: the corner doorway turning right (corner_door_left mirrored: door in the right wall).
name: corner_door_right
map: map.yaml
start: {x: 2.5, y: 7.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 13.0, y: 2.5, theta: 0.0, tolerance: 0.5}
timeout_s: 120.0
seed: 0
