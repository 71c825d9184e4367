"""The domain: the hybrid leash model, SE(2) geometry, occupancy maps, scenarios and their
configuration. Depends on nothing else in the repository."""
