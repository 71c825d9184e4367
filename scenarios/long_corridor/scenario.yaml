# Tests: a long route (~40 m) through 1.8 m corridors: past two side doors, a T junction whose
# east branch is a dead end, two 90 degree turns and a 1.0 m door into the goal room.
name: long_corridor
map: map.yaml
start: {x: 2.0, y: 1.9, theta: 0.0}
person: {phi: 0.0}
goal: {x: 25.0, y: 17.5, theta: 1.5708, tolerance: 0.5}
timeout_s: 240.0
seed: 0
