# The paper's guiding run (Xiao et al. ICRA 2021, Fig. 7): room -> 1.5 m doorway -> corridor ->
# 1.0 m side doorway at the corridor's end (needs a slack phase) -> goal room.
name: paper_doorway
map: map.yaml
start: {x: 4.0, y: 4.7, theta: 0.0}   # robot pose [m, m, rad]
person: {phi: 0.0}                     # straight behind the robot, at the leash length
goal: {x: 16.5, y: 8.4, theta: 0.0, tolerance: 0.5}   # the person's destination [m, m, rad, m]
timeout_s: 120.0
seed: 0
