# Tests: an S-bend through two offset 1.0 m doors across a 2.4 m deep middle room.
name: s_bend
map: map.yaml
start: {x: 2.0, y: 4.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 11.5, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 120.0
seed: 0
