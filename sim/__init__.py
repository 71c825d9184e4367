"""The simulated world: the Mini Cheetah's velocity tracking, the leash, the person and the
sensors (architecture §5). It stands in for the robot and must not reuse the planner's model.

Public API: `sim.node.SimNode` (the LCM process, `SimNode.from_scenario(scenario, seed=...)`),
`sim.world.World` (the same world in-process: `World.from_scenario`, `step(dt, command)`,
`robot_pose`, `person_xy`, `tension`, `taut`, `collisions`, `lidar_ranges()`,
`depth_image()`), `sim.config.SimConfig` (the scenario's `sim:` section) and
`sim.excitation` (the identification run)."""
