# Tests: a corner doorway like the paper's, turning left: a 1.6 m corridor ending in a 0.9 m door
# in its left wall (a taut pair cuts the corner into the jamb; a slack phase lets it through).
name: corner_door_left
map: map.yaml
start: {x: 2.5, y: 3.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 13.0, y: 7.5, theta: 0.0, tolerance: 0.5}
timeout_s: 120.0
seed: 0
