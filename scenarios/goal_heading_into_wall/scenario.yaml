# Tests: a goal beside a wall whose given heading is infeasible: facing the upper wall (pi/2) the
# robot, l0 = 1.2 m ahead of the person, would stand 0.7 m past the wall's face. The planner should
# plan to the nearest feasible final configuration (another heading or a slack leash) and say so.
name: goal_heading_into_wall
map: map.yaml
start: {x: 2.5, y: 3.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 7.5, y: 5.3, theta: 1.5708, tolerance: 0.5}
timeout_s: 90.0
seed: 0
