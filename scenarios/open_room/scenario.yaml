# A 10 m x 8 m empty room: the simplest guided walk.
name: open_room
map: map.yaml
start: {x: 2.5, y: 4.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 7.5, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 60.0
seed: 0
