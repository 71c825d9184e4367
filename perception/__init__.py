"""Perception: lidar localization, person detection and tracking, gimbal pointing, hybrid state."""
