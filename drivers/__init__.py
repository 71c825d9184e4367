"""Real-robot sensor drivers: the RPLIDAR, the depth camera and the gimbal + leash load cell.

Each driver is a `runtime.node.Node` that publishes exactly the channels and types the sim
publishes (`lidar_scan`, `depth_image`, `gimbal_state`, `leash_tension`), so nothing
downstream changes between the sim and the robot. Protocol and device logic live here; the
processes in `apps/` are thin shells.
"""

from runtime.cli import UserError


class DeviceError(UserError):
    """A device that is missing or does not speak its protocol (one line, names the device)."""
