# Tests: a goal 0.5 m from the end wall with no heading given (`goal.theta` omitted = any
# heading); a heading of 0 would put the robot, l0 ahead of the person, 0.7 m past the wall.
name: goal_by_wall_any_heading
map: map.yaml
start: {x: 2.5, y: 3.0, theta: 0.0}
person: {phi: 0.0}
goal: {x: 9.3, y: 3.0, tolerance: 0.5}
timeout_s: 90.0
seed: 0
