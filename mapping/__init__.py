"""Offline mapping: scan-matching SLAM with a pose graph over recorded lidar logs (CARMEN or LCM),
building the occupancy maps that scenarios and localization use."""
