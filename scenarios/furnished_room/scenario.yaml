# Tests: a furnished room, two rows of tables and shelves with 1.1-1.4 m gaps; the direct gap
# (1.2 m) is on the line to the goal.
name: furnished_room
map: map.yaml
start: {x: 1.8, y: 4.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 10.0, y: 4.0, theta: 0.0, tolerance: 0.5}
timeout_s: 120.0
seed: 0
