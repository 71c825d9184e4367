# A 2 m wide, 15.6 m long corridor.
name: straight_corridor
map: map.yaml
start: {x: 2.5, y: 2.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 13.0, y: 2.0, theta: 0.0, tolerance: 0.5}
timeout_s: 60.0
seed: 0
