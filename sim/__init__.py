"""The simulated world: the Mini Cheetah's velocity tracking, the leash, the person and the
sensors (DESIGN section 5). It stands in for the robot and must not reuse the planner's model."""
