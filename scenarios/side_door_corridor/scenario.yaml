# Tests: a 1.0 m side door half-way along a 1.6 m corridor, into a room (a 90 degree turn
# through the door, with corridor left on both sides).
name: side_door_corridor
map: map.yaml
start: {x: 2.0, y: 1.8, theta: 0.0}
person: {phi: 0.0}
goal: {x: 8.0, y: 5.5, theta: 1.5708, tolerance: 0.5}
timeout_s: 120.0
seed: 0
